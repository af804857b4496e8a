//! The annotation file of one frame, in the water-tank layout (`BoxAnnotations/<name>.xml`):
//! the same elements, order and indentation as the real `marine-debris-aris3k-*.xml` files,
//! boxes as top-left corner plus width and height in pixels.

use super::fan::{FRAME_HEIGHT, FRAME_WIDTH};
use super::render::Label;

/// What the `<database>` element says, so nobody mistakes these frames for real ones.
const DATABASE: &str = "sonarmatch synthetic forward-looking sonar";

/// Escapes the five characters XML reserves.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// The annotation XML for the frame `image_file` (a file name in `Images/`) with `labels`.
pub fn annotation(image_file: &str, labels: &[Label]) -> String {
    let file = escape(image_file);
    let mut xml = format!(
        "<?xml version=\"1.0\" ?>\n<annotation>\n\t<folder>Images</folder>\n\
         \t<filename>{file}</filename>\n\t<path>Images/{file}</path>\n\t<source>\n\
         \t\t<database>{DATABASE}</database>\n\t\t<annotation>COCO Format - x y w h</annotation>\n\
         \t\t<images>Synthetic</images>\n\t</source>\n\t<size>\n\
         \t\t<width>{FRAME_WIDTH}</width>\n\t\t<height>{FRAME_HEIGHT}</height>\n\
         \t\t<depth>1</depth>\n\t</size>\n\t<segmented>0</segmented>\n"
    );
    for label in labels {
        let b = label.bbox;
        xml.push_str(&format!(
            "\t<object>\n\t\t<name>{}</name>\n\t\t<bndbox>\n\t\t\t<x>{}</x>\n\t\t\t<y>{}</y>\n\
             \t\t\t<w>{}</w>\n\t\t\t<h>{}</h>\n\t\t</bndbox>\n\t</object>\n",
            escape(label.name),
            b.x,
            b.y,
            b.w,
            b.h
        ));
    }
    xml.push_str("</annotation>\n");
    xml
}

#[cfg(test)]
mod tests {
    use super::super::render::PixelBox;
    use super::*;

    #[test]
    fn matches_the_water_tank_layout_and_parses() {
        let labels = [Label {
            name: "Can",
            bbox: PixelBox {
                x: 142,
                y: 112,
                w: 37,
                h: 39,
            },
        }];
        let xml = annotation("synth-00000.png", &labels);
        // The object element exactly as in marine-debris-aris3k-0.xml.
        assert!(xml.contains(
            "\t<object>\n\t\t<name>Can</name>\n\t\t<bndbox>\n\t\t\t<x>142</x>\n\t\t\t<y>112</y>\n\t\t\t<w>37</w>\n\t\t\t<h>39</h>\n\t\t</bndbox>\n\t</object>\n"
        ));
        assert!(xml.contains("<size>\n\t\t<width>320</width>\n\t\t<height>480</height>\n\t\t<depth>1</depth>\n\t</size>"));
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "annotation");
        let filename = root
            .children()
            .find(|n| n.has_tag_name("filename"))
            .unwrap();
        assert_eq!(filename.text(), Some("synth-00000.png"));
        assert_eq!(
            root.children().filter(|n| n.has_tag_name("object")).count(),
            1
        );
    }

    #[test]
    fn escapes_reserved_characters() {
        assert_eq!(escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&apos;");
    }
}
