//! A scene's `[[actor.compute]]` table checked into a [`UserKernelSpec`] (part of
//! [`super::setup`]): the entry and parameter names, parameter values, the time limits and
//! the colour map's range.

use std::path::PathBuf;

use super::schema::ComputeDef;
use super::validation::{bad, in_range};
use crate::compute::user::{FieldRange, ParamValue, UserKernelSpec};

/// Validates one `[[actor.compute]]` table: the spec (path as written) and the range it
/// names, if any.
pub(super) fn compute_spec(
    c: &ComputeDef,
    at: &str,
) -> anyhow::Result<(UserKernelSpec, Option<FieldRange>)> {
    if c.kernel.trim().is_empty() {
        return Err(bad(
            at,
            "kernel",
            "\"\"",
            "a path to an OpenCL C file",
            "kernel = \"kernels/examples/mean_curvature.cl\"",
        ));
    }
    let ident = |s: &str| {
        !s.is_empty()
            && !s.starts_with(|c: char| c.is_ascii_digit())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if let Some(e) = &c.entry {
        if !ident(e) {
            return Err(bad(
                at,
                "entry",
                &format!("\"{e}\""),
                "a C identifier (letters, digits, _)",
                "entry = \"mean_curvature\", the name after __kernel void",
            ));
        }
    }
    let mut params = std::collections::BTreeMap::new();
    for (name, v) in &c.params {
        let field = format!("params.{name}");
        if !ident(name) {
            return Err(bad(
                at,
                &field,
                &v.to_string(),
                "a parameter named like a C identifier",
                "name it as the kernel's argument is named",
            ));
        }
        let number = |x: &toml::Value| match x {
            toml::Value::Integer(i) => Some(*i as f64),
            toml::Value::Float(f) => Some(*f),
            _ => None,
        };
        let value = match v {
            toml::Value::Integer(i) => ParamValue::Int(*i),
            toml::Value::Float(f) if f.is_finite() => ParamValue::Float(*f),
            toml::Value::Boolean(b) => ParamValue::Int(*b as i64),
            toml::Value::Array(a)
                if (1..=4).contains(&a.len())
                    && a.iter().all(|x| number(x).is_some_and(f64::is_finite)) =>
            {
                ParamValue::Vector(a.iter().filter_map(number).collect())
            }
            other => {
                return Err(bad(
                    at,
                    &field,
                    &other.to_string(),
                    "a finite number, a boolean, or 1 to 4 finite numbers",
                    "e.g. params = { amplitude = 0.05, seed = 0, axis = [0.0, 1.0, 0.0] }",
                ))
            }
        };
        params.insert(name.clone(), value);
    }
    let max_ms = match c.max_ms {
        Some(m) => in_range(
            at,
            "max_ms",
            m,
            (0.0, true),
            600_000.0,
            "give milliseconds a launch may take, e.g. max_ms = 1000.0",
        )?,
        None => crate::compute::user::DEFAULT_MAX_MS,
    };
    let timeout_s = match c.timeout_s {
        Some(t) => Some(in_range(
            at,
            "timeout_s",
            t,
            (0.0, true),
            crate::compute::user::MAX_TIMEOUT_S,
            "give the seconds a frame may run before the run ends, e.g. timeout_s = 5.0",
        )?),
        None => None,
    };
    let range = match &c.field_range {
        None => None,
        Some(toml::Value::String(s)) if s == "auto" => Some(FieldRange::Auto),
        Some(toml::Value::Array(a)) if a.len() == 2 => {
            let f = |x: &toml::Value| match x {
                toml::Value::Integer(i) => Some(*i as f64),
                toml::Value::Float(f) => Some(*f),
                _ => None,
            };
            match (f(&a[0]), f(&a[1])) {
                (Some(lo), Some(hi))
                    if lo.is_finite()
                        && hi.is_finite()
                        && lo < hi
                        && lo.abs() < 1e30
                        && hi.abs() < 1e30 =>
                {
                    Some(FieldRange::Fixed(lo as f32, hi as f32))
                }
                _ => {
                    return Err(bad(
                        at,
                        "field_range",
                        &c.field_range
                            .as_ref()
                            .map(|v| v.to_string())
                            .unwrap_or_default(),
                        "[lo, hi] with finite lo < hi (|x| < 1e30), or \"auto\"",
                        "field_range = [0.0, 1.0]",
                    ))
                }
            }
        }
        Some(other) => {
            return Err(bad(
                at,
                "field_range",
                &other.to_string(),
                "[lo, hi] or \"auto\"",
                "field_range = [0.0, 1.0], or leave it out for auto",
            ))
        }
    };
    Ok((
        UserKernelSpec {
            path: PathBuf::from(&c.kernel),
            entry: c.entry.clone(),
            params,
            normals_after: c.normals,
            max_ms,
            timeout_s,
        },
        range,
    ))
}
