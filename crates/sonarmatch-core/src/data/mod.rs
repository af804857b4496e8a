//! Labelled sonar data in: box-annotated frames ([`frames`]), their XML ([`annotation`]),
//! class-per-folder crop sets ([`crops`]) and CSVs of image pairs ([`csv_pairs`]).

pub mod annotation;
pub mod crops;
pub mod csv_pairs;
pub mod frames;
pub mod image_io;

pub use annotation::{Annotation, FrameAnnotation};
pub use frames::{Dataset, Frame, LoadReport};
