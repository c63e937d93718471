//! Placeholder until the IO module lands.
use crate::error::{Error, Result};
pub struct MeshArrays { pub positions: Vec<f64>, pub triangles: Vec<u32>, pub polygons_triangulated: usize }
pub fn read_mesh(_p: &std::path::Path) -> Result<MeshArrays> { Err(Error::Io("todo".into())) }
