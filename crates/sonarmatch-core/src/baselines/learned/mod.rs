//! Random forests and support vector machines on downsampled pixels.
