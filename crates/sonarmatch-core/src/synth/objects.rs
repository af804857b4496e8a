//! The synthetic objects: ten classes of marine debris, each a height field built from a few
//! solid primitives, with per-instance variation of size and proportions.
//!
//! A height field (height above the seabed at each point of the ground plane) is enough for a
//! forward-looking sonar at a low grazing angle: the renderer derives the surface normal from
//! it (the highlight) and casts the acoustic shadow from it along each beam, so both change
//! with the object's pose. Lengths are in frame pixels.

use rand::Rng;

/// The classes the synthetic sonar draws. The names are the water-tank data's, so that the
/// same class lists (and split D) apply to both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ObjectClass {
    Bottle,
    Can,
    Chain,
    DrinkCarton,
    Hook,
    Propeller,
    Tire,
    Valve,
    ShampooBottle,
    StandingBottle,
}

impl ObjectClass {
    /// Every class, in a fixed order.
    pub const ALL: [ObjectClass; 10] = [
        ObjectClass::Bottle,
        ObjectClass::Can,
        ObjectClass::Chain,
        ObjectClass::DrinkCarton,
        ObjectClass::Hook,
        ObjectClass::Propeller,
        ObjectClass::Tire,
        ObjectClass::Valve,
        ObjectClass::ShampooBottle,
        ObjectClass::StandingBottle,
    ];

    /// The class name written into the annotation files.
    pub fn name(self) -> &'static str {
        match self {
            ObjectClass::Bottle => "Bottle",
            ObjectClass::Can => "Can",
            ObjectClass::Chain => "Chain",
            ObjectClass::DrinkCarton => "Drink-carton",
            ObjectClass::Hook => "Hook",
            ObjectClass::Propeller => "Propeller",
            ObjectClass::Tire => "Tire",
            ObjectClass::Valve => "Valve",
            ObjectClass::ShampooBottle => "Shampoo-bottle",
            ObjectClass::StandingBottle => "Standing-bottle",
        }
    }

    /// Acoustic reflectivity of the class's material relative to the seabed: metal echoes
    /// more strongly than rubber or plastic, which is part of what tells the classes apart.
    fn reflectivity(self) -> f32 {
        match self {
            ObjectClass::Chain | ObjectClass::Hook | ObjectClass::Valve => 5.0,
            ObjectClass::Can | ObjectClass::Propeller => 4.4,
            ObjectClass::Bottle | ObjectClass::StandingBottle => 3.4,
            ObjectClass::Tire => 2.6,
            ObjectClass::DrinkCarton | ObjectClass::ShampooBottle => 3.0,
        }
    }
}

/// A 2-D point or vector on the ground plane.
pub type Vec2 = (f32, f32);

fn sub(a: Vec2, b: Vec2) -> Vec2 {
    (a.0 - b.0, a.1 - b.1)
}

fn norm(a: Vec2) -> f32 {
    (a.0 * a.0 + a.1 * a.1).sqrt()
}

fn rotate(a: Vec2, angle: f32) -> Vec2 {
    let (s, c) = angle.sin_cos();
    (c * a.0 - s * a.1, s * a.0 + c * a.1)
}

/// Height of a round profile of radius `r` at distance `d` from its axis, with the axis at
/// `r` above `base`: a cylinder lying on the ground seen in cross-section.
fn round_profile(base: f32, r: f32, d: f32) -> Option<f32> {
    (d < r).then(|| base + r + (r * r - d * d).sqrt())
}

/// One solid piece of an object. `z0` lifts a piece off the ground (a handwheel on its stem).
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// A cylinder lying on the ground from `a` to `b`; flat ends when `flat`, else rounded.
    Rod {
        a: Vec2,
        b: Vec2,
        r: f32,
        z0: f32,
        flat: bool,
    },
    /// A vertical cylinder standing on the ground.
    Disc { c: Vec2, r: f32, h: f32 },
    /// A ring lying flat (a tyre, a wheel).
    Torus { c: Vec2, rm: f32, rt: f32, z0: f32 },
    /// A box of half-length `hl`, half-width `hw`, turned by `angle`, with a roof `ridge`
    /// higher along its long axis than at its sides.
    Block {
        c: Vec2,
        hl: f32,
        hw: f32,
        angle: f32,
        h: f32,
        ridge: f32,
    },
    /// A tilted elliptical plate (a propeller blade): `tilt` is the rise across its width.
    Plate {
        c: Vec2,
        a: f32,
        b: f32,
        angle: f32,
        h: f32,
        tilt: f32,
    },
}

/// The lowest height a tilted plate keeps, so that a blade never sinks into the ground.
const PLATE_MIN_HEIGHT: f32 = 0.5;

impl Primitive {
    /// Height at `p`, or `None` where the piece does not cover `p`.
    fn height(&self, p: Vec2) -> Option<f32> {
        match *self {
            Primitive::Rod { a, b, r, z0, flat } => {
                let ab = sub(b, a);
                let len2 = ab.0 * ab.0 + ab.1 * ab.1;
                let ap = sub(p, a);
                let t = if len2 > 0.0 {
                    (ap.0 * ab.0 + ap.1 * ab.1) / len2
                } else {
                    0.0
                };
                if flat && !(0.0..=1.0).contains(&t) {
                    return None;
                }
                let t = t.clamp(0.0, 1.0);
                let d = norm(sub(p, (a.0 + t * ab.0, a.1 + t * ab.1)));
                round_profile(z0, r, d)
            }
            Primitive::Disc { c, r, h } => (norm(sub(p, c)) < r).then_some(h),
            Primitive::Torus { c, rm, rt, z0 } => {
                round_profile(z0, rt, (norm(sub(p, c)) - rm).abs())
            }
            Primitive::Block {
                c,
                hl,
                hw,
                angle,
                h,
                ridge,
            } => {
                let q = rotate(sub(p, c), -angle);
                (q.0.abs() < hl && q.1.abs() < hw).then(|| h + ridge * (1.0 - q.1.abs() / hw))
            }
            Primitive::Plate {
                c,
                a,
                b,
                angle,
                h,
                tilt,
            } => {
                let q = rotate(sub(p, c), -angle);
                let e = (q.0 / a).powi(2) + (q.1 / b).powi(2);
                (e < 1.0).then(|| (h + tilt * q.1 / b).max(PLATE_MIN_HEIGHT))
            }
        }
    }

    /// Distance from the origin beyond which the piece covers nothing.
    fn extent(&self) -> f32 {
        match *self {
            Primitive::Rod { a, b, r, .. } => norm(a).max(norm(b)) + r,
            Primitive::Disc { c, r, .. } => norm(c) + r,
            Primitive::Torus { c, rm, rt, .. } => norm(c) + rm + rt,
            Primitive::Block { c, hl, hw, .. } => norm(c) + (hl * hl + hw * hw).sqrt(),
            Primitive::Plate { c, a, b, .. } => norm(c) + a.max(b),
        }
    }
}

/// One object instance: its class, its pieces in object coordinates (centred on the origin),
/// and its material.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// The labelled class; `None` for clutter (rocks nobody labelled).
    pub class: Option<ObjectClass>,
    pub parts: Vec<Primitive>,
    /// Echo strength relative to the seabed.
    pub reflectivity: f32,
    /// Radius of the disc around the origin that holds every piece.
    pub radius: f32,
}

impl Shape {
    fn new(class: Option<ObjectClass>, parts: Vec<Primitive>, reflectivity: f32) -> Shape {
        let radius = parts.iter().map(Primitive::extent).fold(0.0, f32::max);
        Shape {
            class,
            parts,
            reflectivity,
            radius,
        }
    }

    /// Height above the seabed at `p` (object coordinates), or `None` off the object.
    pub fn height(&self, p: Vec2) -> Option<f32> {
        if norm(p) > self.radius {
            return None;
        }
        self.parts
            .iter()
            .filter_map(|part| part.height(p))
            .reduce(f32::max)
            // A half-buried piece covers only where it rises above the ground.
            .filter(|&h| h > 0.0)
    }

    /// A new instance of `class` with its own size and proportions.
    pub fn random(class: ObjectClass, rng: &mut impl Rng) -> Shape {
        // Instances of one material differ a little in how strongly they echo.
        let reflectivity = class.reflectivity() * rng.random_range(0.8..1.25);
        let parts = match class {
            ObjectClass::Bottle => bottle(rng),
            ObjectClass::Can => can(rng),
            ObjectClass::Chain => chain(rng),
            ObjectClass::DrinkCarton => drink_carton(rng),
            ObjectClass::Hook => hook(rng),
            ObjectClass::Propeller => propeller(rng),
            ObjectClass::Tire => tire(rng),
            ObjectClass::Valve => valve(rng),
            ObjectClass::ShampooBottle => shampoo_bottle(rng),
            ObjectClass::StandingBottle => standing_bottle(rng),
        };
        Shape::new(Some(class), parts, reflectivity)
    }

    /// A rock or a lump of debris that nobody labelled: background clutter, from grains a few
    /// pixels wide to stones the size of a small object.
    pub fn rock(rng: &mut impl Rng) -> Shape {
        let big = rng.random_bool(BIG_ROCK_FRACTION);
        let size = if big {
            rng.random_range(5.0..10.0)
        } else {
            rng.random_range(1.5..4.0)
        };
        let parts = (0..rng.random_range(1..=3))
            .map(|_| {
                let off = (
                    rng.random_range(-size..size) * 0.5,
                    rng.random_range(-size..size) * 0.5,
                );
                let angle: f32 = rng.random_range(0.0..std::f32::consts::TAU);
                let len = rng.random_range(0.0..size);
                Primitive::Rod {
                    a: off,
                    b: (off.0 + len * angle.cos(), off.1 + len * angle.sin()),
                    r: size * rng.random_range(0.4..0.8),
                    // Half buried: lumps, not whole cylinders.
                    z0: -size * 0.3,
                    flat: false,
                }
            })
            .collect();
        Shape::new(None, parts, rng.random_range(1.5..4.0))
    }
}

/// Share of clutter that is stone-sized rather than grain-sized.
const BIG_ROCK_FRACTION: f64 = 0.2;

fn rod(a: Vec2, b: Vec2, r: f32, flat: bool) -> Primitive {
    Primitive::Rod {
        a,
        b,
        r,
        z0: 0.0,
        flat,
    }
}

/// A bottle lying on its side: body, tapering shoulder, neck and cap.
fn bottle(rng: &mut impl Rng) -> Vec<Primitive> {
    let len = rng.random_range(44.0..60.0);
    let r = rng.random_range(6.5..9.0);
    let neck_frac = rng.random_range(0.22..0.32);
    let body_end = len / 2.0 - neck_frac * len;
    let neck_r = r * rng.random_range(0.32..0.45);
    vec![
        rod((-len / 2.0, 0.0), (body_end, 0.0), r, true),
        rod(
            (body_end, 0.0),
            (body_end + 0.3 * neck_frac * len, 0.0),
            r * 0.7,
            false,
        ),
        rod((body_end, 0.0), (len / 2.0, 0.0), neck_r, true),
        rod((len / 2.0 - 2.5, 0.0), (len / 2.0, 0.0), neck_r * 1.3, true),
    ]
}

/// A can lying on its side, with raised rims at both ends.
fn can(rng: &mut impl Rng) -> Vec<Primitive> {
    let len = rng.random_range(20.0..28.0);
    let r = rng.random_range(7.0..9.5);
    let rim = 1.5;
    vec![
        rod((-len / 2.0, 0.0), (len / 2.0, 0.0), r, true),
        rod((-len / 2.0, 0.0), (-len / 2.0 + rim, 0.0), r + 0.8, true),
        rod((len / 2.0 - rim, 0.0), (len / 2.0, 0.0), r + 0.8, true),
    ]
}

/// A chain of links lying along a gentle curve, alternately flat and on edge.
fn chain(rng: &mut impl Rng) -> Vec<Primitive> {
    let links = rng.random_range(6..=10);
    let link_len = rng.random_range(11.0..14.0);
    let wire = rng.random_range(1.6..2.2);
    let link_half_width = link_len * 0.32;
    let pitch = link_len - 2.0 * wire;
    let bend = rng.random_range(-0.12..0.12);
    let mut parts = Vec::new();
    let mut pos: Vec2 = (-(links as f32) * pitch / 2.0, 0.0);
    let mut dir = -bend * links as f32 / 2.0;
    for i in 0..links {
        let c = (
            pos.0 + dir.cos() * pitch / 2.0,
            pos.1 + dir.sin() * pitch / 2.0,
        );
        let along = rotate((link_len / 2.0 - wire, 0.0), dir);
        let across = rotate((0.0, link_half_width - wire), dir);
        if i % 2 == 0 {
            // A flat link: an oval loop of wire, two sides and two rounded ends.
            for s in [-1.0, 1.0] {
                let off = (across.0 * s, across.1 * s);
                let a = (c.0 - along.0 * 0.5 + off.0, c.1 - along.1 * 0.5 + off.1);
                let b = (c.0 + along.0 * 0.5 + off.0, c.1 + along.1 * 0.5 + off.1);
                parts.push(rod(a, b, wire, false));
                let e = (c.0 + along.0 * s, c.1 + along.1 * s);
                parts.push(rod(
                    (e.0 - across.0 * 0.6, e.1 - across.1 * 0.6),
                    (e.0 + across.0 * 0.6, e.1 + across.1 * 0.6),
                    wire,
                    false,
                ));
            }
        } else {
            // A link on its edge: from above, a narrow bar as high as the link is wide.
            parts.push(Primitive::Block {
                c,
                hl: link_len / 2.0,
                hw: wire,
                angle: dir,
                h: 2.0 * link_half_width,
                ridge: 0.0,
            });
        }
        pos = (pos.0 + dir.cos() * pitch, pos.1 + dir.sin() * pitch);
        dir += bend;
    }
    parts
}

/// A drink carton: a box with a gabled top.
fn drink_carton(rng: &mut impl Rng) -> Vec<Primitive> {
    vec![Primitive::Block {
        c: (0.0, 0.0),
        hl: rng.random_range(12.0..16.0),
        hw: rng.random_range(8.0..11.0),
        angle: 0.0,
        h: rng.random_range(12.0..18.0),
        ridge: rng.random_range(2.0..5.0),
    }]
}

/// A fishing hook: a shank, a bend made of short segments, a barb and an eye.
fn hook(rng: &mut impl Rng) -> Vec<Primitive> {
    let shank = rng.random_range(30.0..42.0);
    let wire = rng.random_range(2.5..3.5);
    let bend_r = rng.random_range(9.0..13.0);
    let bend_span = rng.random_range(3.3..3.9);
    let top = (0.0, -shank / 2.0);
    let bottom = (0.0, shank / 2.0);
    let mut parts = vec![rod(top, bottom, wire, false)];
    let centre = (bend_r, shank / 2.0);
    let steps = 7;
    let mut prev = bottom;
    let mut angle = std::f32::consts::PI;
    for _ in 0..steps {
        // The bend turns from the bottom of the shank back up, clockwise seen from above.
        angle -= bend_span / steps as f32;
        let next = (
            centre.0 + bend_r * angle.cos(),
            centre.1 - bend_r * angle.sin(),
        );
        parts.push(rod(prev, next, wire, false));
        prev = next;
    }
    let barb = (prev.0 - wire * 2.0, prev.1 + wire * 1.5);
    parts.push(rod(prev, barb, wire * 0.7, false));
    parts.push(Primitive::Torus {
        c: (top.0, top.1 - wire * 2.0),
        rm: wire * 1.6,
        rt: wire * 0.8,
        z0: 0.0,
    });
    parts
}

/// A ship's propeller lying flat: a hub and three or four pitched blades.
fn propeller(rng: &mut impl Rng) -> Vec<Primitive> {
    let hub_r = rng.random_range(6.0..8.0);
    let blades = rng.random_range(3..=4);
    let blade_len = rng.random_range(18.0..26.0);
    let blade_w = rng.random_range(4.5..6.5);
    let pitch = rng.random_range(2.0..4.0);
    let mut parts = vec![Primitive::Disc {
        c: (0.0, 0.0),
        r: hub_r,
        h: rng.random_range(9.0..13.0),
    }];
    for k in 0..blades {
        let angle = k as f32 * std::f32::consts::TAU / blades as f32;
        let c = rotate((hub_r + blade_len / 2.0 - 2.0, 0.0), angle);
        parts.push(Primitive::Plate {
            c,
            a: blade_len / 2.0,
            b: blade_w,
            angle,
            h: 3.5,
            tilt: pitch,
        });
    }
    parts
}

/// A tyre lying flat, with tread blocks round its outside.
fn tire(rng: &mut impl Rng) -> Vec<Primitive> {
    let rm = rng.random_range(22.0..30.0);
    let rt = rng.random_range(5.5..8.0);
    let mut parts = vec![Primitive::Torus {
        c: (0.0, 0.0),
        rm,
        rt,
        z0: 0.0,
    }];
    let treads = rng.random_range(14..=22);
    for k in 0..treads {
        let angle = k as f32 * std::f32::consts::TAU / treads as f32;
        parts.push(Primitive::Block {
            c: rotate((rm + rt * 0.75, 0.0), angle),
            hl: rt * 0.3,
            hw: 1.5,
            angle,
            h: rt * 1.4,
            ridge: 0.0,
        });
    }
    parts
}

/// A gate valve lying on its side: a pipe with flanges, and a handwheel on a stem.
fn valve(rng: &mut impl Rng) -> Vec<Primitive> {
    let len = rng.random_range(30.0..40.0);
    let r = rng.random_range(4.5..6.0);
    let wheel_r = rng.random_range(9.0..13.0);
    let wheel_z = 2.0 * r + rng.random_range(4.0..8.0);
    let mut parts = vec![
        rod((-len / 2.0, 0.0), (len / 2.0, 0.0), r, true),
        rod((-len / 2.0, 0.0), (-len / 2.0 + 3.0, 0.0), r + 3.0, true),
        rod((len / 2.0 - 3.0, 0.0), (len / 2.0, 0.0), r + 3.0, true),
        Primitive::Disc {
            c: (0.0, 0.0),
            r: 2.5,
            h: wheel_z + 2.0,
        },
        Primitive::Torus {
            c: (0.0, 0.0),
            rm: wheel_r,
            rt: 1.8,
            z0: wheel_z,
        },
    ];
    let spokes = rng.random_range(3..=4);
    let turn = rng.random_range(0.0..std::f32::consts::PI);
    for k in 0..spokes {
        let angle = turn + k as f32 * std::f32::consts::PI / spokes as f32;
        let end = rotate((wheel_r, 0.0), angle);
        parts.push(Primitive::Rod {
            a: (-end.0, -end.1),
            b: end,
            r: 1.2,
            z0: wheel_z,
            flat: true,
        });
    }
    parts
}

/// A flat shampoo bottle lying down: a rounded slab with a cap at one end.
fn shampoo_bottle(rng: &mut impl Rng) -> Vec<Primitive> {
    let hl = rng.random_range(16.0..22.0);
    let hw = rng.random_range(8.0..11.0);
    let cap_r = rng.random_range(3.0..4.5);
    vec![
        Primitive::Block {
            c: (0.0, 0.0),
            hl,
            hw,
            angle: 0.0,
            h: rng.random_range(4.0..6.0),
            ridge: rng.random_range(3.0..5.0),
        },
        rod(
            (hl, 0.0),
            (hl + rng.random_range(4.0..7.0), 0.0),
            cap_r,
            true,
        ),
    ]
}

/// A bottle standing upright: a tall disc with a taller, narrower neck.
fn standing_bottle(rng: &mut impl Rng) -> Vec<Primitive> {
    let r = rng.random_range(8.0..11.0);
    let h = rng.random_range(14.0..22.0);
    vec![
        Primitive::Disc {
            c: (0.0, 0.0),
            r,
            h,
        },
        Primitive::Disc {
            c: (0.0, 0.0),
            r: r * rng.random_range(0.35..0.45),
            h: h + rng.random_range(4.0..7.0),
        },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ten_distinct_class_names() {
        let mut names: Vec<_> = ObjectClass::ALL.iter().map(|c| c.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), 10);
        assert!(!names.contains(&"Wall"));
    }

    #[test]
    fn primitives_have_hand_computed_heights() {
        // A rod of radius 4 on the ground: its top is 2r = 8 above its axis line, and at
        // distance 2 from the axis it is 4 + sqrt(16 - 4) = 4 + 3.4641 = 7.4641.
        let r = rod((-10.0, 0.0), (10.0, 0.0), 4.0, true);
        assert!((r.height((0.0, 0.0)).unwrap() - 8.0).abs() < 1e-4);
        assert!((r.height((3.0, 2.0)).unwrap() - 7.4641).abs() < 1e-3);
        assert_eq!(r.height((0.0, 4.5)), None);
        // Flat ends cover nothing past the end; rounded ends do.
        assert_eq!(r.height((11.0, 0.0)), None);
        assert!(rod((-10.0, 0.0), (10.0, 0.0), 4.0, false)
            .height((11.0, 0.0))
            .is_some());
        // A torus of major radius 10, tube 2: at distance 10 from the centre its top is 4.
        let t = Primitive::Torus {
            c: (0.0, 0.0),
            rm: 10.0,
            rt: 2.0,
            z0: 0.0,
        };
        assert!((t.height((0.0, 10.0)).unwrap() - 4.0).abs() < 1e-4);
        assert_eq!(t.height((0.0, 0.0)), None);
        // A block turned by 90 degrees: half-length 10 now runs along y.
        let b = Primitive::Block {
            c: (0.0, 0.0),
            hl: 10.0,
            hw: 2.0,
            angle: std::f32::consts::FRAC_PI_2,
            h: 5.0,
            ridge: 2.0,
        };
        assert!((b.height((0.0, 9.0)).unwrap() - 7.0).abs() < 1e-4);
        // At x = 1, half-way to the side (hw 2): 5 + 2 * (1 - 0.5) = 6.
        assert!((b.height((1.0, 0.0)).unwrap() - 6.0).abs() < 1e-4);
        assert_eq!(b.height((9.0, 0.0)), None);
    }

    #[test]
    fn every_class_makes_varied_instances_of_plausible_size() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for class in ObjectClass::ALL {
            let a = Shape::random(class, &mut rng);
            let b = Shape::random(class, &mut rng);
            assert_ne!(a, b, "{class:?} instances should differ");
            for s in [&a, &b] {
                // Boxes of the real data are about 20 to 90 px: the radius must fit that.
                assert!(s.radius > 8.0 && s.radius < 50.0, "{class:?} {}", s.radius);
                // The object covers a fair part of its disc: a 1-px grid over its square.
                let r = s.radius.ceil() as i32;
                let solid = (-r..r)
                    .flat_map(|x| (-r..r).map(move |y| (x as f32, y as f32)))
                    .filter(|&p| s.height(p).is_some())
                    .count();
                assert!(solid > 100, "{class:?}: {solid} solid points");
            }
        }
    }
}
