//! Box annotations in XML: the water-tank layout (`<bndbox><x><y><w><h>`) and Pascal VOC
//! (`<bndbox><xmin><ymin><xmax><ymax>`), recognised per box.

use std::path::Path;

use crate::geometry::BBox;
use crate::{Error, Result};

/// One labelled box.
#[derive(Debug, Clone, PartialEq)]
pub struct Annotation {
    pub class: String,
    pub bbox: BBox,
}

/// The contents of one annotation file.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameAnnotation {
    /// The image file name the annotation refers to (`<filename>`).
    pub filename: String,
    /// `<size>`, when given.
    pub size: Option<(u32, u32)>,
    pub objects: Vec<Annotation>,
}

/// Reads and parses an annotation file.
pub fn read(path: &Path) -> Result<FrameAnnotation> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path)
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, name: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(name))
}

fn child_text<'a>(node: roxmltree::Node<'a, '_>, name: &str) -> Option<&'a str> {
    child(node, name).and_then(|c| c.text()).map(str::trim)
}

/// Parses annotation XML; `path` names the file in errors.
pub fn parse(text: &str, path: &Path) -> Result<FrameAnnotation> {
    let err = |message: String| Error::Annotation {
        path: path.to_path_buf(),
        message,
    };
    let doc = roxmltree::Document::parse(text).map_err(|e| err(format!("malformed XML: {e}")))?;
    let root = doc.root_element();
    if !root.has_tag_name("annotation") {
        return Err(err(format!(
            "root element is <{}>, expected <annotation>",
            root.tag_name().name()
        )));
    }
    let filename = child_text(root, "filename")
        .filter(|f| !f.is_empty())
        .ok_or_else(|| err("no <filename>".into()))?
        .to_string();
    let size = match child(root, "size") {
        None => None,
        Some(size) => {
            let dim = |name: &str| -> Result<u32> {
                let text =
                    child_text(size, name).ok_or_else(|| err(format!("<size> has no <{name}>")))?;
                text.parse::<u32>()
                    .map_err(|_| err(format!("<size><{name}> is {text:?}, not a whole number")))
            };
            Some((dim("width")?, dim("height")?))
        }
    };
    let mut objects = Vec::new();
    for (index, object) in root
        .children()
        .filter(|c| c.has_tag_name("object"))
        .enumerate()
    {
        let class = child_text(object, "name")
            .filter(|n| !n.is_empty())
            .ok_or_else(|| err(format!("object {index} has no <name>")))?
            .to_string();
        let bndbox = child(object, "bndbox")
            .ok_or_else(|| err(format!("object {index} ({class}) has no <bndbox>")))?;
        let number = |name: &str| -> Result<Option<f32>> {
            match child_text(bndbox, name) {
                None => Ok(None),
                Some(t) => t.parse::<f32>().map(Some).map_err(|_| {
                    err(format!(
                        "object {index} ({class}): <{name}> is {t:?}, not a number"
                    ))
                }),
            }
        };
        let bbox = match (number("x")?, number("y")?, number("w")?, number("h")?) {
            (Some(x), Some(y), Some(w), Some(h)) => BBox::new(x, y, w, h),
            _ => match (
                number("xmin")?,
                number("ymin")?,
                number("xmax")?,
                number("ymax")?,
            ) {
                (Some(x0), Some(y0), Some(x1), Some(y1)) => BBox::new(x0, y0, x1 - x0, y1 - y0),
                _ => {
                    return Err(err(format!(
                        "object {index} ({class}): <bndbox> needs <x><y><w><h> or \
                         <xmin><ymin><xmax><ymax>"
                    )))
                }
            },
        };
        if !(bbox.x.is_finite() && bbox.y.is_finite() && bbox.w.is_finite() && bbox.h.is_finite()) {
            return Err(err(format!("object {index} ({class}): non-finite box")));
        }
        objects.push(Annotation { class, bbox });
    }
    Ok(FrameAnnotation {
        filename,
        size,
        objects,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const WATERTANK: &str = r#"<?xml version="1.0" ?>
<annotation><filename>a.png</filename><size><width>320</width><height>480</height><depth>1</depth></size>
<object><name>Wall</name><bndbox><x>11</x><y>28</y><w>190</w><h>82</h></bndbox></object>
<object><name>Can</name><bndbox><x>142</x><y>112</y><w>37</w><h>39</h></bndbox></object>
</annotation>"#;

    #[test]
    fn reads_the_watertank_layout() {
        let a = parse(WATERTANK, Path::new("a.xml")).unwrap();
        assert_eq!(a.filename, "a.png");
        assert_eq!(a.size, Some((320, 480)));
        assert_eq!(a.objects.len(), 2);
        assert_eq!(a.objects[1].class, "Can");
        assert_eq!(a.objects[1].bbox, BBox::new(142.0, 112.0, 37.0, 39.0));
    }

    #[test]
    fn reads_pascal_voc() {
        let voc = "<annotation><filename>b.png</filename><object><name>Tire</name>\
                   <bndbox><xmin>10</xmin><ymin>20</ymin><xmax>40</xmax><ymax>60</ymax></bndbox>\
                   </object></annotation>";
        let a = parse(voc, Path::new("b.xml")).unwrap();
        // xmax - xmin = 30 wide, ymax - ymin = 40 tall.
        assert_eq!(a.objects[0].bbox, BBox::new(10.0, 20.0, 30.0, 40.0));
        assert_eq!(a.size, None);
    }

    #[test]
    fn malformed_and_truncated_xml_name_the_file() {
        let cut = &WATERTANK[..WATERTANK.len() / 2];
        let e = parse(cut, Path::new("cut.xml")).unwrap_err().to_string();
        assert!(e.contains("cut.xml") && e.contains("malformed"), "{e}");
        let bad = WATERTANK.replace("<w>37</w>", "<w>wide</w>");
        let e = parse(&bad, Path::new("bad.xml")).unwrap_err().to_string();
        assert!(e.contains("bad.xml") && e.contains("\"wide\""), "{e}");
        let nobox =
            "<annotation><filename>c.png</filename><object><name>Can</name></object></annotation>";
        assert!(parse(nobox, Path::new("c.xml")).is_err());
    }
}
