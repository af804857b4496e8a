//! Rendering one synthetic sonar frame: the scene (seabed, objects, clutter, tank wall) is
//! imaged beam by beam in polar coordinates, as a forward-looking sonar does, then resampled
//! into the 320x480 Cartesian fan.
//!
//! Per beam the renderer walks outwards in range and keeps the steepest line of sight that
//! any object has blocked so far: seabed behind an object stays dark (the acoustic shadow,
//! longer for taller objects and at longer range), and an object's surfaces echo by how
//! squarely they face the sonar (the highlight). Then come the sonar's own effects: the
//! vertical beam pattern and time-varied gain (brightness against range), the beam and pulse
//! widths (blur), multiplicative speckle and an additive noise floor.

use image::GrayImage;
use rand::Rng;

use super::fan::{
    self, Polar, APEX_X, APEX_Y, FRAME_HEIGHT, FRAME_WIDTH, HALF_ANGLE, RANGE_MAX, RANGE_MIN,
};
use super::objects::{Shape, Vec2};

/// Beams across the fan: twice the ARIS 3000's 128, so thin parts (chain wire) are sampled.
const BEAMS: usize = 256;
/// Range samples: one a pixel from the near edge to the far arc.
const RANGE_BINS: usize = (RANGE_MAX - RANGE_MIN) as usize;
/// Range at which the time-varied gain is 1 (the middle of the fan).
const GAIN_REFERENCE_RANGE: f32 = 500.0;
/// Echo intensity that shows as white (255), before the square-root display compression.
const DISPLAY_SATURATION: f32 = 2.4;
/// Echo left in an acoustic shadow (multipath and reverberation never make it fully black).
const SHADOW_LEVEL: f32 = 0.06;
/// Step of the finite differences that give an object's surface normal, in pixels.
const NORMAL_STEP: f32 = 0.75;
/// How far past the wall's face its echo is traced for its box (in decay lengths).
const WALL_BOX_DECAYS: f32 = 2.5;
/// Gap kept between an object's box and the wall, in pixels.
const WALL_CLEARANCE: f32 = 6.0;
/// Gap kept between two object boxes, in pixels.
const BOX_CLEARANCE: u32 = 4;
/// Tries to place one object before it is left out of the frame.
const PLACEMENT_TRIES: usize = 60;

/// A box in whole pixels: top-left corner and size, as written into the annotation files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl PixelBox {
    /// Whether the two boxes, each grown by `gap` pixels, overlap.
    fn near(&self, other: &PixelBox, gap: u32) -> bool {
        self.x < other.x + other.w + gap
            && other.x < self.x + self.w + gap
            && self.y < other.y + other.h + gap
            && other.y < self.y + self.h + gap
    }

    /// Whether all four corners lie inside the fan.
    pub fn inside_fan(&self) -> bool {
        let (x0, y0) = (self.x as f32, self.y as f32);
        let (x1, y1) = ((self.x + self.w) as f32, (self.y + self.h) as f32);
        [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
            .iter()
            .all(|&(x, y)| fan::contains(x, y))
    }
}

/// One labelled box of a rendered frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// Class name: an [`ObjectClass`](super::objects::ObjectClass) name, or `"Wall"`.
    pub name: &'static str,
    pub bbox: PixelBox,
}

/// The name of the tank wall's boxes, as in the water-tank data.
pub const WALL_CLASS: &str = "Wall";

/// An object (or a piece of clutter) placed on the seabed.
#[derive(Debug, Clone)]
struct Placed {
    shape: Shape,
    centre: Vec2,
    angle: f32,
    scale: f32,
    reflectivity: f32,
}

impl Placed {
    fn radius(&self) -> f32 {
        self.shape.radius * self.scale
    }

    fn height(&self, p: Vec2) -> Option<f32> {
        let d = (p.0 - self.centre.0, p.1 - self.centre.1);
        let r = self.radius();
        if d.0 * d.0 + d.1 * d.1 > r * r {
            return None;
        }
        let (s, c) = (-self.angle).sin_cos();
        let q = (
            (c * d.0 - s * d.1) / self.scale,
            (s * d.0 + c * d.1) / self.scale,
        );
        self.shape.height(q).map(|h| h * self.scale)
    }

    /// The box of the pixels whose centres the object covers, or `None` if it covers none.
    fn footprint(&self) -> Option<PixelBox> {
        let r = self.radius();
        let x0 = (self.centre.0 - r).floor().max(0.0) as u32;
        let y0 = (self.centre.1 - r).floor().max(0.0) as u32;
        let x1 = ((self.centre.0 + r).ceil() as u32).min(FRAME_WIDTH - 1);
        let y1 = ((self.centre.1 + r).ceil() as u32).min(FRAME_HEIGHT - 1);
        let mut bounds: Option<(u32, u32, u32, u32)> = None;
        for row in y0..=y1 {
            for col in x0..=x1 {
                if self.height((col as f32 + 0.5, row as f32 + 0.5)).is_some() {
                    let b = bounds.get_or_insert((col, row, col, row));
                    *b = (b.0.min(col), b.1.min(row), b.2.max(col), b.3.max(row));
                }
            }
        }
        bounds.map(|(a, b, c, d)| PixelBox {
            x: a,
            y: b,
            w: c - a + 1,
            h: d - b + 1,
        })
    }
}

/// The tank wall: a vertical plane across the far part of the fan. Behind its face the
/// sonar sees a band of bright, decaying echo (the wall and its multipath), then nothing.
#[derive(Debug, Clone)]
struct Wall {
    point: Vec2,
    /// Unit normal pointing away from the sonar.
    normal: Vec2,
    decay: f32,
    strength: f32,
    /// Bright lines parallel to the face (multipath, the wall's structure): depth behind the
    /// face, width and extra strength of each.
    streaks: Vec<(f32, f32, f32)>,
}

impl Wall {
    /// Signed distance of `p` behind the face (negative on the sonar's side).
    fn depth(&self, p: Vec2) -> f32 {
        (p.0 - self.point.0) * self.normal.0 + (p.1 - self.point.1) * self.normal.1
    }

    fn echo(&self, depth: f32) -> f32 {
        let streaks: f32 = self
            .streaks
            .iter()
            .map(|&(at, width, extra)| extra * (-((depth - at) / width).powi(2)).exp())
            .sum();
        self.strength * (1.0 + streaks) * (-depth / self.decay).exp()
    }
}

/// Smooth random texture: value noise on a square lattice, interpolated with smoothstep.
#[derive(Debug, Clone)]
struct Lattice {
    cell: f32,
    cols: usize,
    values: Vec<f32>,
}

impl Lattice {
    fn random(cell: f32, rng: &mut impl Rng) -> Lattice {
        let cols = (FRAME_WIDTH as f32 / cell).ceil() as usize + 2;
        let rows = (FRAME_HEIGHT as f32 / cell).ceil() as usize + 2;
        let values = (0..cols * rows)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        Lattice { cell, cols, values }
    }

    fn at(&self, p: Vec2) -> f32 {
        let fx = (p.0 / self.cell).max(0.0);
        let fy = (p.1 / self.cell).max(0.0);
        let rows = self.values.len() / self.cols;
        let (ix, iy) = (
            (fx as usize).min(self.cols - 2),
            (fy as usize).min(rows - 2),
        );
        let smooth = |t: f32| {
            let t = t.clamp(0.0, 1.0);
            t * t * (3.0 - 2.0 * t)
        };
        let (tx, ty) = (smooth(fx - ix as f32), smooth(fy - iy as f32));
        let v = |x: usize, y: usize| self.values[y * self.cols + x];
        let top = v(ix, iy) * (1.0 - tx) + v(ix + 1, iy) * tx;
        let bottom = v(ix, iy + 1) * (1.0 - tx) + v(ix + 1, iy + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }
}

/// Distance from a scratch (in widths) past which its echo is negligible (exp(-16)).
const SCRATCH_REACH: f32 = 4.0;

/// A straight scratch or furrow in the seabed that echoes a little more than its surround.
#[derive(Debug, Clone)]
struct Scratch {
    a: Vec2,
    b: Vec2,
    width: f32,
    strength: f32,
}

impl Scratch {
    fn at(&self, p: Vec2) -> f32 {
        // Most points are far from a scratch: reject them by its box before any arithmetic.
        let reach = SCRATCH_REACH * self.width;
        if p.0 < self.a.0.min(self.b.0) - reach
            || p.0 > self.a.0.max(self.b.0) + reach
            || p.1 < self.a.1.min(self.b.1) - reach
            || p.1 > self.a.1.max(self.b.1) + reach
        {
            return 0.0;
        }
        let ab = (self.b.0 - self.a.0, self.b.1 - self.a.1);
        let len2 = ab.0 * ab.0 + ab.1 * ab.1;
        let t = ((p.0 - self.a.0) * ab.0 + (p.1 - self.a.1) * ab.1) / len2;
        if !(0.0..=1.0).contains(&t) {
            return 0.0;
        }
        let d = ((p.0 - self.a.0 - t * ab.0).powi(2) + (p.1 - self.a.1 - t * ab.1).powi(2)).sqrt();
        self.strength * (-(d / self.width).powi(2)).exp()
    }
}

/// The seabed's reflectivity: a mean level, three octaves of texture, and scratches.
#[derive(Debug, Clone)]
struct Seabed {
    level: f32,
    octaves: Vec<(Lattice, f32)>,
    scratches: Vec<Scratch>,
}

impl Seabed {
    fn random(rng: &mut impl Rng) -> Seabed {
        // Cell sizes and weights: patches of silt (tens of px) down to grain (a few px).
        let octaves = [(64.0, 0.45), (20.0, 0.25), (5.0, 0.15)]
            .iter()
            .map(|&(cell, weight)| (Lattice::random(cell, rng), weight))
            .collect();
        let scratches = (0..rng.random_range(3..12))
            .map(|_| {
                let a = (
                    rng.random_range(0.0..FRAME_WIDTH as f32),
                    rng.random_range(0.0..FRAME_HEIGHT as f32),
                );
                let angle: f32 = rng.random_range(0.0..std::f32::consts::TAU);
                let len = rng.random_range(40.0..220.0);
                Scratch {
                    a,
                    b: (a.0 + len * angle.cos(), a.1 + len * angle.sin()),
                    width: rng.random_range(0.6..1.6),
                    strength: rng.random_range(0.3..0.9),
                }
            })
            .collect();
        Seabed {
            level: rng.random_range(0.8..1.2),
            octaves,
            scratches,
        }
    }

    fn reflectivity(&self, p: Vec2) -> f32 {
        let texture: f32 = self.octaves.iter().map(|(l, w)| w * l.at(p)).sum();
        let scratches: f32 = self.scratches.iter().map(|s| s.at(p)).sum();
        (self.level * (1.0 + texture) + scratches).max(0.05)
    }
}

/// How this frame's sonar is set up and tuned; drawn afresh for every frame.
#[derive(Debug, Clone)]
struct Sonar {
    /// Height of the transducer above the seabed, in pixels: sets the grazing angle and so
    /// the length of every shadow.
    height: f32,
    /// Depression angle of the vertical beam's axis, and its width (radians).
    tilt: f32,
    vertical_width: f32,
    /// Exponent of the time-varied gain, `(r / r_ref)^tvg`.
    tvg: f32,
    /// Overall gain.
    gain: f32,
    /// Number of looks of the gamma speckle (lower is grainier).
    speckle_looks: u32,
    /// Mean of the additive noise floor.
    noise_floor: f32,
    /// Per-beam gain ripple (uneven transducer elements: faint radial stripes).
    beam_gain: Vec<f32>,
}

impl Sonar {
    fn random(rng: &mut impl Rng) -> Sonar {
        let mut walk = 0.0f32;
        let beam_gain = (0..BEAMS)
            .map(|_| {
                walk = 0.85 * walk + rng.random_range(-0.04..0.04);
                1.0 + walk
            })
            .collect();
        Sonar {
            height: rng.random_range(170.0..260.0),
            tilt: rng.random_range(24.0f32..32.0).to_radians(),
            vertical_width: rng.random_range(11.0f32..16.0).to_radians(),
            tvg: rng.random_range(0.6..1.6),
            gain: rng.random_range(0.7..1.35),
            speckle_looks: rng.random_range(2..=6),
            noise_floor: rng.random_range(0.004..0.015),
            beam_gain,
        }
    }

    /// Brightness against range for a seabed at this sonar's height: the vertical beam
    /// pattern at the grazing angle, times the time-varied gain.
    fn range_gain(&self, range: f32) -> f32 {
        let grazing = (self.height / range).atan();
        let pattern = (-((grazing - self.tilt) / self.vertical_width).powi(2)).exp();
        pattern * (range / GAIN_REFERENCE_RANGE).powf(self.tvg) * self.gain
    }
}

/// Settings of the scene drawing that the generator's configuration decides.
#[derive(Debug, Clone, Copy)]
pub struct SceneSettings {
    pub min_objects: usize,
    pub max_objects: usize,
    pub wall_probability: f64,
    pub max_clutter: usize,
}

/// Everything in view in one frame.
#[derive(Debug, Clone)]
pub struct Scene {
    sonar: Sonar,
    seabed: Seabed,
    items: Vec<Placed>,
    wall: Option<Wall>,
    labels: Vec<Label>,
}

impl Scene {
    /// Draws a scene: a sonar setup, a seabed, maybe a wall, between `min_objects` and
    /// `max_objects` labelled objects (instances drawn from `instances`, any pose), and
    /// unlabelled clutter. An object that finds no free place in the fan after
    /// [`PLACEMENT_TRIES`] is left out, so a crowded frame may hold fewer.
    pub fn random(instances: &[Shape], settings: SceneSettings, rng: &mut impl Rng) -> Scene {
        let sonar = Sonar::random(rng);
        let seabed = Seabed::random(rng);
        let wall = rng.random_bool(settings.wall_probability).then(|| {
            let range = rng.random_range(RANGE_MAX - 150.0..RANGE_MAX - 30.0);
            let bearing = rng.random_range(-HALF_ANGLE..HALF_ANGLE);
            let turn: f32 = bearing + rng.random_range(-0.7..0.7);
            Wall {
                point: fan::to_cartesian(Polar { range, bearing }),
                normal: (turn.sin(), -turn.cos()),
                decay: rng.random_range(12.0..35.0),
                strength: rng.random_range(1.2..2.5),
                streaks: (0..rng.random_range(2..6))
                    .map(|_| {
                        (
                            rng.random_range(0.0..40.0),
                            rng.random_range(1.0..3.0),
                            rng.random_range(0.5..1.5),
                        )
                    })
                    .collect(),
            }
        });
        let mut scene = Scene {
            sonar,
            seabed,
            items: Vec::new(),
            wall,
            labels: Vec::new(),
        };
        if let Some(b) = scene.wall_box() {
            scene.labels.push(Label {
                name: WALL_CLASS,
                bbox: b,
            });
        }
        let count = rng.random_range(settings.min_objects..=settings.max_objects);
        for _ in 0..count {
            if instances.is_empty() {
                break;
            }
            let shape = &instances[rng.random_range(0..instances.len())];
            scene.place(shape, rng);
        }
        for _ in 0..rng.random_range(0..=settings.max_clutter) {
            let rock = Shape::rock(rng);
            scene.place(&rock, rng);
        }
        scene
    }

    /// The labelled boxes (the wall's first, if any).
    pub fn labels(&self) -> &[Label] {
        &self.labels
    }

    /// Tries to place `shape` at a random pose where its box lies inside the fan, clear of
    /// the wall and of every labelled box. Returns whether it found a place.
    fn place(&mut self, shape: &Shape, rng: &mut impl Rng) -> bool {
        for _ in 0..PLACEMENT_TRIES {
            let polar = Polar {
                range: rng.random_range(RANGE_MIN + 20.0..RANGE_MAX - 20.0),
                bearing: rng.random_range(-HALF_ANGLE..HALF_ANGLE),
            };
            let item = Placed {
                shape: shape.clone(),
                centre: fan::to_cartesian(polar),
                angle: rng.random_range(0.0..std::f32::consts::TAU),
                scale: rng.random_range(0.9..1.1),
                reflectivity: shape.reflectivity * rng.random_range(0.85..1.15),
            };
            let Some(bbox) = item.footprint() else {
                continue;
            };
            let clear_of_wall = self.wall.as_ref().is_none_or(|w| {
                let (x0, y0) = (bbox.x as f32, bbox.y as f32);
                let (x1, y1) = ((bbox.x + bbox.w) as f32, (bbox.y + bbox.h) as f32);
                [(x0, y0), (x1, y0), (x0, y1), (x1, y1)]
                    .iter()
                    .all(|&p| w.depth(p) < -WALL_CLEARANCE)
            });
            let clear_of_boxes = self
                .labels
                .iter()
                .filter(|l| l.name != WALL_CLASS)
                .all(|l| !l.bbox.near(&bbox, BOX_CLEARANCE));
            if bbox.inside_fan() && clear_of_wall && clear_of_boxes {
                if let Some(class) = shape.class {
                    self.labels.push(Label {
                        name: class.name(),
                        bbox,
                    });
                }
                self.items.push(item);
                return true;
            }
        }
        false
    }

    /// The box of the wall's echo inside the fan, if there is a wall and it shows.
    fn wall_box(&self) -> Option<PixelBox> {
        let wall = self.wall.as_ref()?;
        let mut bounds: Option<(u32, u32, u32, u32)> = None;
        for row in 0..FRAME_HEIGHT {
            for col in 0..FRAME_WIDTH {
                let p = (col as f32 + 0.5, row as f32 + 0.5);
                let d = wall.depth(p);
                if d >= 0.0 && d < WALL_BOX_DECAYS * wall.decay && fan::contains(p.0, p.1) {
                    let b = bounds.get_or_insert((col, row, col, row));
                    *b = (b.0.min(col), b.1.min(row), b.2.max(col), b.3.max(row));
                }
            }
        }
        bounds.map(|(a, b, c, d)| PixelBox {
            x: a,
            y: b,
            w: c - a + 1,
            h: d - b + 1,
        })
    }

    /// Highest object surface at `p` and the item it belongs to.
    fn surface(&self, items: &[usize], p: Vec2) -> Option<(f32, usize)> {
        items
            .iter()
            .filter_map(|&i| self.items[i].height(p).map(|h| (h, i)))
            .reduce(|a, b| if b.0 > a.0 { b } else { a })
    }

    /// Echo intensity of every polar sample, before speckle: `[range bin][beam]`.
    fn echoes(&self) -> Vec<f32> {
        let sonar = &self.sonar;
        let mut out = vec![0.0f32; RANGE_BINS * BEAMS];
        for beam in 0..BEAMS {
            let bearing = beam_bearing(beam as f32);
            // Only the items whose disc this beam crosses.
            let items: Vec<usize> = (0..self.items.len())
                .filter(|&i| {
                    let it = &self.items[i];
                    let c = fan::to_polar(it.centre.0, it.centre.1);
                    let half = (it.radius() / c.range).min(1.0).asin() + 0.01;
                    (c.bearing - bearing).abs() < half
                })
                .collect();
            // The shallowest descent of a blocked line of sight so far: a point at range r
            // and height h is hidden when h < sonar.height - min_slope * r.
            let mut min_slope = f32::INFINITY;
            for bin in 0..RANGE_BINS {
                let range = bin_range(bin as f32);
                let p = fan::to_cartesian(Polar { range, bearing });
                let behind_wall = self
                    .wall
                    .as_ref()
                    .map(|w| (w, w.depth(p)))
                    .filter(|&(_, depth)| depth >= 0.0);
                let echo = match behind_wall {
                    Some((wall, depth)) => wall.echo(depth) * sonar.gain,
                    None => {
                        let to_sonar = (APEX_X - p.0, APEX_Y - p.1);
                        let e = match self.surface(&items, p) {
                            Some((h, i)) => {
                                let item = &self.items[i];
                                let hs = |q: Vec2| item.height(q).unwrap_or(0.0);
                                let gx = (hs((p.0 + NORMAL_STEP, p.1))
                                    - hs((p.0 - NORMAL_STEP, p.1)))
                                    / (2.0 * NORMAL_STEP);
                                let gy = (hs((p.0, p.1 + NORMAL_STEP))
                                    - hs((p.0, p.1 - NORMAL_STEP)))
                                    / (2.0 * NORMAL_STEP);
                                let n = (-gx, -gy, 1.0);
                                let s = (to_sonar.0, to_sonar.1, sonar.height - h);
                                let facing =
                                    (n.0 * s.0 + n.1 * s.1 + n.2 * s.2) / (len3(n) * len3(s));
                                let hidden = h < sonar.height - min_slope * range;
                                min_slope = min_slope.min((sonar.height - h) / range);
                                let e = item.reflectivity * facing.max(0.0);
                                if hidden {
                                    e * SHADOW_LEVEL
                                } else {
                                    e
                                }
                            }
                            None => {
                                let facing =
                                    sonar.height / len3((to_sonar.0, to_sonar.1, sonar.height));
                                let e = self.seabed.reflectivity(p) * facing;
                                if min_slope * range < sonar.height {
                                    e * SHADOW_LEVEL
                                } else {
                                    e
                                }
                            }
                        };
                        e * sonar.range_gain(range)
                    }
                };
                out[bin * BEAMS + beam] = echo * sonar.beam_gain[beam];
            }
        }
        out
    }

    /// Renders the scene: echoes, blurred by beam and pulse width, speckled, resampled
    /// into the fan and compressed to 8 bits. Pixels outside the fan are 0; inside they are
    /// at least 1, so the fan can always be told from the outside.
    pub fn render(&self, rng: &mut impl Rng) -> GrayImage {
        let echoes = blur(&self.echoes());
        let looks = self.sonar.speckle_looks;
        let speckled: Vec<f32> = echoes
            .iter()
            .map(|&e| e * gamma_unit_mean(looks, rng) + self.sonar.noise_floor * exponential(rng))
            .collect();
        let mut img = GrayImage::new(FRAME_WIDTH, FRAME_HEIGHT);
        for (px, polar) in img.pixels_mut().zip(pixel_polar()) {
            if let Some(p) = polar {
                let intensity = sample(&speckled, *p);
                let v = (intensity / DISPLAY_SATURATION).max(0.0).sqrt() * 255.0;
                px.0[0] = v.round().clamp(1.0, 255.0) as u8;
            }
        }
        img
    }
}

/// The polar coordinates of every pixel centre in the fan (`None` outside), row by row:
/// the same for every frame, so computed once.
fn pixel_polar() -> &'static [Option<Polar>] {
    static MAP: std::sync::OnceLock<Vec<Option<Polar>>> = std::sync::OnceLock::new();
    MAP.get_or_init(|| {
        (0..FRAME_HEIGHT)
            .flat_map(|row| (0..FRAME_WIDTH).map(move |col| (col, row)))
            .map(|(col, row)| {
                fan::pixel_in_fan(col, row)
                    .then(|| fan::to_polar(col as f32 + 0.5, row as f32 + 0.5))
            })
            .collect()
    })
}

fn len3(v: (f32, f32, f32)) -> f32 {
    (v.0 * v.0 + v.1 * v.1 + v.2 * v.2).sqrt()
}

/// Bearing of a (fractional) beam index.
fn beam_bearing(beam: f32) -> f32 {
    -HALF_ANGLE + (beam + 0.5) * (2.0 * HALF_ANGLE / BEAMS as f32)
}

/// Range of a (fractional) range-bin index.
fn bin_range(bin: f32) -> f32 {
    RANGE_MIN + (bin + 0.5) * ((RANGE_MAX - RANGE_MIN) / RANGE_BINS as f32)
}

/// Bilinear sample of a polar grid at a polar point (clamped to the grid).
fn sample(grid: &[f32], p: Polar) -> f32 {
    let fb = ((p.bearing + HALF_ANGLE) / (2.0 * HALF_ANGLE) * BEAMS as f32 - 0.5)
        .clamp(0.0, (BEAMS - 1) as f32);
    let fr = ((p.range - RANGE_MIN) / (RANGE_MAX - RANGE_MIN) * RANGE_BINS as f32 - 0.5)
        .clamp(0.0, (RANGE_BINS - 1) as f32);
    let (b0, r0) = (fb as usize, fr as usize);
    let (b1, r1) = ((b0 + 1).min(BEAMS - 1), (r0 + 1).min(RANGE_BINS - 1));
    let (tb, tr) = (fb - b0 as f32, fr - r0 as f32);
    let v = |r: usize, b: usize| grid[r * BEAMS + b];
    let near = v(r0, b0) * (1.0 - tb) + v(r0, b1) * tb;
    let far = v(r1, b0) * (1.0 - tb) + v(r1, b1) * tb;
    near * (1.0 - tr) + far * tr
}

/// Beam pattern across beams: the main lobe spans about two of our half-width beams (the
/// ARIS's 0.2-0.3 degree beams), with weak side lobes.
const BEAM_TAPS: [f32; 5] = [0.1, 0.2, 0.4, 0.2, 0.1];
/// Pulse length along range: about two range bins.
const PULSE_TAPS: [f32; 3] = [0.25, 0.5, 0.25];

/// Convolves the polar grid with the centred kernel `taps`, along range or across beams,
/// repeating the edge samples.
fn convolve(grid: &[f32], taps: &[f32], along_range: bool) -> Vec<f32> {
    let half = taps.len() / 2;
    let mut out = vec![0.0f32; grid.len()];
    for r in 0..RANGE_BINS {
        for b in 0..BEAMS {
            out[r * BEAMS + b] = taps
                .iter()
                .enumerate()
                .map(|(k, &w)| {
                    let (rr, bb) = if along_range {
                        ((r + k).saturating_sub(half).min(RANGE_BINS - 1), b)
                    } else {
                        (r, (b + k).saturating_sub(half).min(BEAMS - 1))
                    };
                    w * grid[rr * BEAMS + bb]
                })
                .sum();
        }
    }
    out
}

/// The beam width (across beams) and the pulse length (along range).
fn blur(grid: &[f32]) -> Vec<f32> {
    convolve(&convolve(grid, &BEAM_TAPS, false), &PULSE_TAPS, true)
}

/// An exponential variate of mean 1.
fn exponential(rng: &mut impl Rng) -> f32 {
    // 1 - u lies in (0, 1], so the logarithm is finite.
    let u: f32 = rng.random();
    -(1.0 - u).ln()
}

/// A gamma variate with `looks` degrees of freedom and mean 1: the intensity of fully
/// developed speckle averaged over `looks` independent looks.
fn gamma_unit_mean(looks: u32, rng: &mut impl Rng) -> f32 {
    let looks = looks.max(1);
    (0..looks).map(|_| exponential(rng)).sum::<f32>() / looks as f32
}

#[cfg(test)]
mod tests {
    use super::super::objects::{ObjectClass, Primitive};
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn settings() -> SceneSettings {
        SceneSettings {
            min_objects: 3,
            max_objects: 4,
            wall_probability: 0.5,
            max_clutter: 20,
        }
    }

    fn instances(rng: &mut ChaCha8Rng) -> Vec<Shape> {
        ObjectClass::ALL
            .iter()
            .map(|&c| Shape::random(c, rng))
            .collect()
    }

    #[test]
    fn boxes_lie_in_the_fan_apart_and_outside_is_black() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let shapes = instances(&mut rng);
        let mut walls = 0;
        for _ in 0..20 {
            let scene = Scene::random(&shapes, settings(), &mut rng);
            let objects: Vec<_> = scene
                .labels()
                .iter()
                .filter(|l| l.name != WALL_CLASS)
                .collect();
            walls += scene.labels().len() - objects.len();
            assert!(!objects.is_empty());
            for (i, a) in objects.iter().enumerate() {
                assert!(a.bbox.inside_fan(), "{a:?}");
                assert!(a.bbox.w >= 8 && a.bbox.h >= 8, "{a:?}");
                for b in &objects[i + 1..] {
                    assert!(!a.bbox.near(&b.bbox, 0), "{a:?} {b:?}");
                }
            }
            let img = scene.render(&mut rng);
            for (col, row, px) in img.enumerate_pixels() {
                assert_eq!(px.0[0] > 0, fan::pixel_in_fan(col, row), "{col} {row}");
            }
        }
        assert!(walls > 0 && walls < 20, "{walls} walls in 20 frames");
    }

    #[test]
    fn an_object_is_brighter_than_the_seabed_and_casts_a_shadow() {
        // A standing bottle (radius 10, height 30) straight ahead at range 450 (centre pixel
        // (160, 294)); with the sonar 120 px up, its top's far edge (range 460) hides the
        // seabed out to 460 * 120 / (120 - 30) = 613: a shadow about 150 px long behind it.
        // Its face at range 440.5 (the first bin inside) faces the sonar almost squarely.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut scene = Scene::random(&[], settings(), &mut rng);
        scene.wall = None;
        scene.sonar.height = 120.0;
        scene.items = vec![Placed {
            shape: Shape {
                class: Some(ObjectClass::StandingBottle),
                parts: vec![Primitive::Disc {
                    c: (0.0, 0.0),
                    r: 10.0,
                    h: 30.0,
                }],
                reflectivity: 2.0,
                radius: 10.0,
            },
            centre: (160.0, 294.0),
            angle: 0.0,
            scale: 1.0,
            reflectivity: 2.0,
        }];
        let echoes = scene.echoes();
        let at = |range: f32| echoes[(range - RANGE_MIN) as usize * BEAMS + BEAMS / 2];
        let face = at(440.0);
        let seabed = at(420.0);
        let shadow = at(540.0);
        let beyond = at(640.0);
        assert!(face > 3.0 * seabed, "face {face} seabed {seabed}");
        assert!(shadow < 0.1 * seabed, "shadow {shadow} seabed {seabed}");
        assert!(beyond > 0.1 * seabed, "beyond {beyond} seabed {seabed}");
    }

    #[test]
    fn speckle_has_unit_mean() {
        // The mean of 20,000 gamma(3)/3 draws: standard error sqrt(1/3 / 20000) = 0.004.
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mean: f32 = (0..20_000)
            .map(|_| gamma_unit_mean(3, &mut rng))
            .sum::<f32>()
            / 20_000.0;
        assert!((mean - 1.0).abs() < 0.02, "{mean}");
    }
}
