//! The morphable model as the fit sees it: a `render::Morphable` (shape and expression columns side
//! by side, scaled by √λ; colour, or the colour prior for a shape-only model) and the model
//! vertices of the photo's landmarks.
//!
//! Landmarks map to vertices by a mapping file, or by id: a photo landmark "30" (iBUG-68's nose
//! tip in a `.pts` file, counted from 0) finds the model landmark "30" and takes the vertex nearest
//! to it. The models `build-model` writes carry the 68 iBUG landmarks of their reference under
//! these ids, so their fits need no mapping. A mapping file is JSON: `{"photo id": model}`, where
//! `model` is a model landmark id (a string) or a vertex index (a number).

use crate::error::{Error, Result};
use crate::model::Momo;
use crate::render::morphable::{Basis, Morphable};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

pub struct FitModel {
    /// What the chains render: the model on a decimated mesh (`fitting_vertices`), since a face
    /// 256 px across shows no more detail than ~15k vertices carry and the instance's cost (the
    /// whole basis read per evaluation) and the raster's scale with the vertex count.
    pub morphable: Arc<Morphable>,
    /// The model on its own mesh: landmarks, pictures and the fitted mesh.
    pub full: Arc<Morphable>,
    pub shape_rank: usize,
    pub expression_rank: usize,
    pub color_rank: usize,
    /// The model had no colour part: its colours are the colour prior.
    pub color_prior: bool,
    pub momo: Momo,
    /// The reference vertex nearest each of `momo.landmarks`.
    pub model_landmark_vertices: Vec<u32>,
}

/// The model on a vertex-clustered copy of its mesh: the kept vertices are original ones, so their
/// basis rows are the model's own.
fn decimated(m: &Morphable, reference: &crate::mesh::TriangleMesh, target: usize) -> Morphable {
    let small = crate::mesh::decimate::to_vertex_count(reference, target);
    let index: std::collections::HashMap<[u64; 3], u32> = reference
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| (p.map(f64::to_bits), i as u32))
        .collect();
    let keep: Vec<u32> = small
        .positions
        .iter()
        .map(|p| index[&p.map(f64::to_bits)])
        .collect();
    Morphable {
        triangles: small.triangles,
        positions: m.positions.rows(&keep),
        colors: m.colors.rows(&keep),
    }
}

fn scaled(part: &crate::model::Part) -> Vec<f32> {
    let d = part.dim();
    let mut out = Vec::with_capacity(part.basis.len());
    for k in 0..part.rank() {
        let s = part.variance[k].max(0.0).sqrt() as f32;
        out.extend(part.column(k).iter().map(|&u| u * s));
    }
    debug_assert_eq!(out.len(), d * part.rank());
    out
}

impl FitModel {
    /// From a model; a model without colour gets the colour prior (`model::color::prior`). The
    /// chains render it on about `fitting_vertices` vertices (0: all of them).
    pub fn new(mut momo: Momo, path: &Path, fitting_vertices: usize) -> Result<Self> {
        let color_prior = momo.color.is_none();
        if color_prior {
            crate::model::color::prior::attach_prior(&mut momo, &Default::default()).map_err(
                |e| {
                    Error::file(
                        path,
                        format!("cannot make its colour prior: {}", e.message()),
                    )
                },
            )?;
        }
        let shape = &momo.shape;
        let mut mean: Vec<f32> = shape.mean.iter().map(|&v| v as f32).collect();
        let mut columns = scaled(shape);
        let expression_rank = match &momo.expression {
            Some(e) => {
                for (m, d) in mean.iter_mut().zip(&e.mean) {
                    *m += *d as f32;
                }
                columns.extend(scaled(e));
                e.rank()
            }
            None => 0,
        };
        let color = momo.color.as_ref().expect("attached above");
        let morphable = Morphable {
            triangles: momo.reference.triangles.clone(),
            positions: Basis::new(mean, columns),
            colors: Basis::new(
                color.mean.iter().map(|&v| v as f32).collect(),
                scaled(color),
            ),
        };
        morphable.check().map_err(|e| Error::file(path, e))?;
        let full = Arc::new(morphable);
        let fitting = if fitting_vertices == 0 || fitting_vertices >= momo.reference.positions.len()
        {
            full.clone()
        } else {
            Arc::new(decimated(&full, &momo.reference, fitting_vertices))
        };
        Ok(FitModel {
            morphable: fitting,
            full,
            shape_rank: shape.rank(),
            expression_rank,
            color_rank: color.rank(),
            color_prior,
            model_landmark_vertices: momo
                .landmarks
                .iter()
                .map(|l| crate::register::lines::nearest_vertex(&momo.reference, l.point))
                .collect(),
            momo,
        })
    }

    /// Shape and expression coefficients as the position part's one vector.
    pub fn position_coefficients(&self, shape: &[f64], expression: &[f64]) -> Vec<f64> {
        position_coefficients(self.shape_rank, self.expression_rank, shape, expression)
    }

    /// Model vertex of each photo landmark id that has one (by `mapping`, else by model
    /// landmark id); photo landmarks without a vertex are left out.
    pub fn landmark_vertices(
        &self,
        ids: &[String],
        mapping: Option<&Path>,
    ) -> Result<Vec<Option<u32>>> {
        let n = self.momo.reference.positions.len();
        let by_id = |id: &str| {
            let i = self.momo.landmarks.iter().position(|l| l.id == id)?;
            Some(self.model_landmark_vertices[i])
        };
        let Some(path) = mapping else {
            return Ok(ids.iter().map(|id| by_id(id)).collect());
        };
        let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
        let map: BTreeMap<String, serde_json::Value> = serde_json::from_str(&text).map_err(|e| {
            Error::file(path, format!("not a landmark mapping (JSON object of photo id → model landmark id or vertex index): {e}"))
        })?;
        let mut out = vec![];
        for id in ids {
            out.push(match map.get(id) {
                None => None,
                Some(serde_json::Value::String(m)) => Some(by_id(m).ok_or_else(|| {
                    Error::file(
                        path,
                        format!(
                            "maps '{id}' to model landmark '{m}', which the model does not have"
                        ),
                    )
                })?),
                Some(serde_json::Value::Number(v)) => {
                    let v = v.as_u64().filter(|&v| (v as usize) < n).ok_or_else(|| {
                        Error::file(
                            path,
                            format!("maps '{id}' to vertex {v}, not one of the model's {n}"),
                        )
                    })?;
                    Some(v as u32)
                }
                Some(other) => {
                    return Err(Error::file(
                        path,
                        format!("maps '{id}' to {other}: expected a landmark id or a vertex index"),
                    ))
                }
            });
        }
        Ok(out)
    }
}

/// `shape` then `expression` as one vector of `shape_rank + expression_rank` coefficients (missing
/// ones 0, extra ones dropped).
pub fn position_coefficients(
    shape_rank: usize,
    expression_rank: usize,
    shape: &[f64],
    expression: &[f64],
) -> Vec<f64> {
    let mut a = vec![0.0; shape_rank + expression_rank];
    for (i, v) in shape.iter().take(shape_rank).enumerate() {
        a[i] = *v;
    }
    for (i, v) in expression.iter().take(expression_rank).enumerate() {
        a[shape_rank + i] = *v;
    }
    a
}
