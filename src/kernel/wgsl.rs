//! WGSL for a kernel tree: one function per node, `fn kN(ox: u32, oy: u32) -> mat3x3<f32>`, reading
//! the node's features through `fx(ox + i)` (row point) and `fy(oy + i)` (column point).
//! Constants are baked in, so each kernel compiles to straight-line arithmetic; `Kernel::eval` is the
//! CPU twin and follows the same feature layout.

use super::{Kernel, M3};

pub struct Generated {
    /// WGSL source of the node functions; the entry point calls `root`.
    pub source: String,
    pub root: String,
}

pub fn generate(k: &Kernel) -> Generated {
    let mut g = Gen {
        src: String::new(),
        next: 0,
    };
    let root = g.node(k);
    Generated {
        source: g.src,
        root,
    }
}

struct Gen {
    src: String,
    next: usize,
}

fn lit(v: f64) -> String {
    // f32 literals must be written so WGSL parses them as floats and loses nothing representable.
    let f = v as f32;
    if f.is_finite() && f == f.trunc() && f.abs() < 1e7 {
        format!("{f:.1}")
    } else {
        format!("{f:e}")
    }
}

fn mat_lit(m: M3) -> String {
    // WGSL matrices are column-major.
    let col = |c: usize| {
        format!(
            "vec3<f32>({}, {}, {})",
            lit(m[0][c]),
            lit(m[1][c]),
            lit(m[2][c])
        )
    };
    format!("mat3x3<f32>({}, {}, {})", col(0), col(1), col(2))
}

impl Gen {
    fn fresh(&mut self) -> String {
        self.next += 1;
        format!("k{}", self.next)
    }

    fn emit(&mut self, name: &str, body: &str) {
        self.src.push_str(&format!(
            "fn {name}(ox: u32, oy: u32) -> mat3x3<f32> {{\n{body}\n}}\n"
        ));
    }

    fn node(&mut self, k: &Kernel) -> String {
        let name = self.fresh();
        let body = match k {
            Kernel::Gaussian { sigma, scale } => format!(
                "  let d = vec3<f32>(fx(ox) - fy(oy), fx(ox + 1u) - fy(oy + 1u), fx(ox + 2u) - fy(oy + 2u));\n  return diag3({} * exp(-dot(d, d) * {}));",
                lit(scale * scale),
                lit(1.0 / (sigma * sigma))
            ),
            Kernel::BSpline { .. } => "  return diag3(bspline_dim(ox, oy) * bspline_dim(ox + 5u, oy + 5u) * bspline_dim(ox + 10u, oy + 10u));".to_string(),
            Kernel::Scaled(s, inner) => {
                let c = self.node(inner);
                format!("  return {} * {c}(ox, oy);", lit(*s))
            }
            Kernel::Sum(ks) => {
                let mut terms = Vec::new();
                let mut off = 0;
                for kk in ks {
                    let c = self.node(kk);
                    terms.push(format!("{c}(ox + {off}u, oy + {off}u)"));
                    off += kk.feature_len();
                }
                format!("  return {};", terms.join(" + "))
            }
            Kernel::Product(a, b) => {
                let (ca, cb) = (self.node(a), self.node(b));
                let n = a.feature_len();
                format!("  let a = {ca}(ox, oy);\n  let b = {cb}(ox + {n}u, oy + {n}u);\n  return mat3x3<f32>(a[0] * b[0], a[1] * b[1], a[2] * b[2]);")
            }
            Kernel::Weighted(_, inner) => {
                let c = self.node(inner);
                format!("  return (fx(ox) * fy(oy)) * {c}(ox + 1u, oy + 1u);")
            }
            Kernel::Symmetric { normal, inner, .. } => {
                let c = self.node(inner);
                let n = inner.feature_len();
                format!(
                    "  return {c}(ox, oy) + {} * {c}(ox, oy + {n}u);",
                    mat_lit(super::reflection(*normal))
                )
            }
        };
        self.emit(&name, &body);
        name
    }
}
