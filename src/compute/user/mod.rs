//! User kernels (issue 12): a user's OpenCL C file runs every frame on an actor's shared
//! position/normal buffers, bound by argument NAME to a versioned ABI ([`abi`],
//! docs/USER_KERNELS.md, `kernels/pbrcl_user.h`).
//!
//! * [`UserProgram::build`] builds one file (`-cl-kernel-arg-info`, `PBRCL_ABI` defined, the
//!   header inlined, a `#line` so the compiler's log names the user's file:line) and checks
//!   the entry's signature against the ABI and the scene's params; every refusal says which
//!   argument, why, and lists the ABI.
//! * [`UserStages`] (`stages.rs`) runs several of them in order on one mesh as stages of its
//!   device chain ([`crate::compute::Chain`]: its queue, profile, normals pass and publish),
//!   inside the caller's acquire/release bracket: snapshot → each kernel (→ normals when asked) → a scan for
//!   NaN/Inf and the field's range → on a bad value, the snapshot restored and that kernel
//!   stopped (the last good state stays on screen; no NaN reaches GL) → the field packed
//!   into `normals.w` (the renderer's colour map reads it there) → the UV-seam gather.
//!   A kernel slower than its `max_ms` is stopped too. Buffers are made only for the ABI
//!   names some kernel uses.

pub mod abi;
mod limits;
pub mod plain;
mod source;
mod stages;
pub mod trial;
mod watchdog;
mod weight_check;

use std::collections::BTreeMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ocl::core::{self, Kernel, KernelArgAddressQualifier, Program};

use crate::compute::bind::{set_at, Arg};

use crate::compute::{ClContext, ComputeError};
use abi::{Access, ParamType, Slot};
pub use source::{map_log, prepare_source};
pub use stages::{Clock, FrameReport, Prebuilt, StageFailure, StageMesh, Stopped, UserStages};
pub use watchdog::{hang_budget_ms, is_hung, timeout_s};

/// The header users `#include`; the host inlines it (the binary carries no kernels folder).
pub const HEADER: &str = include_str!("../../../kernels/pbrcl_user.h");
/// The host's helper kernels (scan, pack).
pub(crate) const SUPPORT: &str = include_str!("../../../kernels/user_support.cl");
/// Work-group size of `pbrcl_scan` (its `reqd_work_group_size`): the chain's, which it
/// launches every client kernel with.
pub(crate) const SCAN_GROUP: usize = crate::compute::chain::WORK_GROUP;
/// The default `max_ms`: a kernel slower than this a frame is stopped.
pub const DEFAULT_MAX_MS: f64 = 1000.0;
/// A frame still running after this many times its kernels' `max_ms` (+ 1 s) is hung.
pub const HANG_FACTOR: f64 = 10.0;
/// The longest `--kernel-timeout` / `timeout_s` (one hour).
pub const MAX_TIMEOUT_S: f64 = 3600.0;

/// One `[[actor.compute]]` table (or `--kernel FILE`), validated by the scene loader.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UserKernelSpec {
    /// The `.cl` file (resolved: relative to the scene's folder or the working directory).
    pub path: PathBuf,
    /// The `__kernel` to run; `None`: the file's only kernel.
    pub entry: Option<String>,
    /// Values for the kernel's non-ABI arguments, by name.
    pub params: BTreeMap<String, ParamValue>,
    /// Recompute vertex normals (area-weighted) from the positions after this kernel.
    pub normals_after: bool,
    /// Longest a launch may take (CL-event ms) before the kernel is stopped.
    pub max_ms: f64,
    /// Seconds a frame of this kernel may run before the run is given up on
    /// (`--kernel-timeout`, the scene's `timeout_s`); `None`: [`HANG_FACTOR`] × `max_ms` + 1 s.
    pub timeout_s: Option<f64>,
}

impl UserKernelSpec {
    /// A spec with the defaults: the file's only kernel, no params, no normals.
    pub fn new(path: impl Into<PathBuf>) -> UserKernelSpec {
        UserKernelSpec {
            path: path.into(),
            entry: None,
            params: BTreeMap::new(),
            normals_after: false,
            max_ms: DEFAULT_MAX_MS,
            timeout_s: None,
        }
    }
}

/// A parameter's value as the scene wrote it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ParamValue {
    Int(i64),
    Float(f64),
    Vector(Vec<f64>),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Int(i) => write!(f, "{i}"),
            ParamValue::Float(x) => write!(f, "{}", crate::params::num(*x)),
            ParamValue::Vector(v) => {
                let parts: Vec<String> = v.iter().map(|x| crate::params::num(*x)).collect();
                write!(f, "[{}]", parts.join(", "))
            }
        }
    }
}

/// Why a `--param NAME=VALUE` argument is refused; `arg` is the whole argument.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ParamArgError {
    #[error("--param {arg}: expected NAME=VALUE\n  fix: e.g. --param cotangent=1")]
    NoValue { arg: String },
    #[error("--param {arg}: \"{value}\" is not a finite number\n  fix: e.g. --param rate=0.5")]
    NotFinite { arg: String, value: String },
    #[error("--param {arg}: at most 4 components (a float4)\n  fix: e.g. --param axis=0,1,0")]
    TooManyComponents { arg: String },
}

/// `NAME=VALUE` from a command line: an integer, a number, or `x,y,z[,w]` for a float4.
pub fn parse_param(arg: &str) -> Result<(String, ParamValue), ParamArgError> {
    let (name, value) = arg
        .split_once('=')
        .ok_or_else(|| ParamArgError::NoValue { arg: arg.into() })?;
    if name.trim().is_empty() {
        return Err(ParamArgError::NoValue { arg: arg.into() });
    }
    let number = |s: &str| -> Result<f64, ParamArgError> {
        match s.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(ParamArgError::NotFinite {
                arg: arg.into(),
                value: s.into(),
            }),
        }
    };
    let v = if value.contains(',') {
        let v: Vec<f64> = value.split(',').map(number).collect::<Result<_, _>>()?;
        if v.len() > 4 {
            return Err(ParamArgError::TooManyComponents { arg: arg.into() });
        }
        ParamValue::Vector(v)
    } else if let Ok(i) = value.trim().parse::<i64>() {
        ParamValue::Int(i)
    } else {
        ParamValue::Float(number(value)?)
    };
    Ok((name.trim().to_string(), v))
}

/// The colour map's range.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum FieldRange {
    /// Each frame's min and max.
    #[default]
    Auto,
    Fixed(f32, f32),
}

/// What can go wrong with a user kernel; each says where and what to do.
#[derive(Debug, thiserror::Error)]
pub enum UserKernelError {
    #[error("{path}: cannot read the kernel: {source}\n  fix: check the path (a scene's paths are relative to the scene's folder)")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: the kernel does not build on {device}:\n{log}\n  fix: correct the lines named above (file:line:column)")]
    Build {
        path: String,
        device: String,
        log: String,
    },
    #[error("{path}: {problem}\n  fix: {fix}")]
    Entry {
        path: String,
        problem: String,
        fix: String,
    },
    /// An argument of the entry kernel that the ABI or the params cannot bind.
    #[error("{0}")]
    Signature(Box<SignatureError>),
    /// A scene parameter that does not fit its argument, or names none.
    #[error("{0}")]
    Param(Box<ParamError>),
    /// A frame that did not finish in its timeout ([`UserKernelSpec::timeout_s`]).
    #[error("{path}: kernel {entry} has run for {seconds:.1} s on frame {frame} and has not finished; OpenCL cannot stop a running kernel, so this run ends here\n  fix: look for a loop that never ends (or raise max_ms / --kernel-timeout if it is only slow)")]
    Hung {
        path: String,
        entry: String,
        seconds: f64,
        frame: u32,
    },
    /// Refused by its first frame's trial ([`trial`]): a crash, a write outside its
    /// buffers; the message names the kernel, its file and what happened.
    #[error("{0}")]
    Trial(String),
    /// Past its size cap ([`crate::input::KERNEL_CAP`]).
    #[error("{0}")]
    Input(crate::input::InputError),
    #[error("OpenCL call failed: {0}")]
    Cl(#[from] core::Error),
    #[error("{0}")]
    Compute(#[from] ComputeError),
}

/// See [`UserKernelError::Signature`].
#[derive(Debug, thiserror::Error)]
#[error("{path}: kernel {entry}, argument {index} `{name}`: {problem}\n  fix: {fix}\n  {abi}")]
pub struct SignatureError {
    pub path: String,
    pub entry: String,
    pub index: u32,
    pub name: String,
    pub problem: String,
    pub fix: String,
    /// The ABI's listing ([`abi::listing`]).
    pub abi: String,
}

/// See [`UserKernelError::Param`].
#[derive(Debug, thiserror::Error)]
#[error("{path}: kernel {entry}: params.{name} = {value}: {problem}\n  fix: {fix}")]
pub struct ParamError {
    pub path: String,
    pub entry: String,
    pub name: String,
    pub value: String,
    pub problem: String,
    pub fix: String,
}

/// One argument of the entry kernel, as bound.
#[derive(Clone, Debug, PartialEq)]
enum Binding {
    Abi { slot: Slot, writes: bool },
    Param(ParamType),
}

/// A built, checked user kernel.
pub struct UserProgram {
    pub spec: UserKernelSpec,
    /// The file's text as read and built (handed to the trial process).
    pub text: Arc<str>,
    /// The entry kernel's name.
    pub entry: String,
    // The program stays alive with its kernel.
    _program: Program,
    kernel: Kernel,
    args: Vec<(u32, String, Binding)>,
}

impl UserProgram {
    /// Reads (once: [`source::kernel_text`]), builds and checks `spec`'s file on `cl`.
    pub fn build(cl: &ClContext, spec: &UserKernelSpec) -> Result<UserProgram, UserKernelError> {
        let text = source::kernel_text(&spec.path)?;
        Self::build_text(cl, spec, text)
    }

    /// Builds and checks `text`, read from `spec.path` (the trial process gets the text
    /// its parent read: a FIFO gives its bytes once).
    pub fn build_text(
        cl: &ClContext,
        spec: &UserKernelSpec,
        text: Arc<str>,
    ) -> Result<UserProgram, UserKernelError> {
        let path = crate::params::printable(&spec.path.display().to_string());
        let source = prepare_source(&spec.path, &text);
        let device = cl.device.device_id;
        let program = core::create_program_with_source(
            &cl.context,
            &[CString::new(source).map_err(|_| UserKernelError::Entry {
                path: path.clone(),
                problem: "the file contains a NUL byte".into(),
                fix: "save it as plain text".into(),
            })?],
        )?;
        let mut opts = format!(
            "-cl-std=CL1.2 -cl-kernel-arg-info -D PBRCL_ABI={}",
            abi::ABI_VERSION
        );
        // The file's own folder for its other #includes (a path with spaces cannot be passed).
        if let Some(dir) = spec.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            let d = dir.display().to_string();
            if !d.contains(char::is_whitespace) {
                opts.push_str(&format!(" -I {d}"));
            }
        }
        let opts = CString::new(opts).expect("no NUL in the options");
        if let Err(e) = core::build_program(&program, Some(&[device]), &opts, None, None) {
            let log =
                core::get_program_build_info(&program, device, core::ProgramBuildInfo::BuildLog)
                    .map(|l| l.to_string())
                    .unwrap_or_else(|_| e.to_string());
            return Err(UserKernelError::Build {
                path: path.clone(),
                device: cl.device.label(),
                log: map_log(&log, &spec.path),
            });
        }
        let names = match core::get_program_info(&program, core::ProgramInfo::KernelNames)? {
            core::ProgramInfoResult::KernelNames(s) => s,
            _ => String::new(),
        };
        let names: Vec<String> = names
            .trim_end_matches('\0')
            .split(';')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect();
        let entry =
            match &spec.entry {
                Some(e) if names.iter().any(|n| n == e) => e.clone(),
                Some(e) => {
                    return Err(UserKernelError::Entry {
                        path,
                        problem: format!(
                            "no __kernel named \"{e}\" (the file has: {})",
                            list_or_none(&names)
                        ),
                        fix: "set entry to one of them, or rename the kernel".into(),
                    })
                }
                None if names.len() == 1 => names[0].clone(),
                None => return Err(UserKernelError::Entry {
                    path,
                    problem: format!(
                        "{} __kernel functions ({}), and no entry says which to run",
                        names.len(),
                        list_or_none(&names)
                    ),
                    fix:
                        "name one: entry = \"…\" in the scene's [[actor.compute]] table, or --entry"
                            .into(),
                }),
            };
        let kernel = core::create_kernel(&program, &entry)?;
        limits::check(cl, &kernel, &path, &entry)?;
        let args = bind_arguments(&kernel, &path, &entry, spec)?;
        Ok(UserProgram {
            spec: spec.clone(),
            text,
            entry,
            _program: program,
            kernel,
            args,
        })
    }

    /// The ABI slots the kernel names.
    fn slots(&self) -> impl Iterator<Item = (Slot, bool)> + '_ {
        self.args.iter().filter_map(|(_, _, b)| match b {
            Binding::Abi { slot, writes } => Some((*slot, *writes)),
            Binding::Param(_) => None,
        })
    }

    /// Whether the kernel may write `slot`.
    pub fn writes(&self, slot: Slot) -> bool {
        self.slots().any(|(s, w)| s == slot && w)
    }

    /// Whether the kernel names `slot`.
    pub fn uses(&self, slot: Slot) -> bool {
        self.slots().any(|(s, _)| s == slot)
    }
}

fn list_or_none(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

/// Checks each argument of `kernel` against the ABI and `spec.params`, sets the params.
fn bind_arguments(
    kernel: &Kernel,
    path: &str,
    entry: &str,
    spec: &UserKernelSpec,
) -> Result<Vec<(u32, String, Binding)>, UserKernelError> {
    // The one argument-info path every kernel is bound by (`compute::bind`).
    let decls = crate::compute::bind::arg_info(kernel)?;
    let mut out = Vec::with_capacity(decls.len());
    for (index, d) in (0u32..).zip(decls) {
        let (name, address, is_const) = (d.name, d.address, d.is_const);
        let type_name = abi::normalise_type(&d.type_name);
        let sig = |problem: String, fix: String| {
            UserKernelError::Signature(Box::new(SignatureError {
                path: path.into(),
                entry: entry.into(),
                index,
                name: name.clone(),
                problem,
                fix,
                abi: abi::listing(),
            }))
        };
        if let Some(a) = abi::lookup(&name) {
            let want_global = a.access != Access::Value;
            let is_global = matches!(
                address,
                KernelArgAddressQualifier::Global | KernelArgAddressQualifier::Constant
            );
            let decl = match a.access {
                Access::Writable => format!("__global {} {}", a.type_name, a.name),
                Access::ReadOnly => format!("__global const {} {}", a.type_name, a.name),
                Access::Value => format!("const {} {}", a.type_name, a.name),
            };
            if type_name != a.type_name || want_global != is_global {
                return Err(sig(
                    format!(
                        "declared as {}{type_name}, but the ABI passes {}",
                        if is_global { "__global " } else { "" },
                        a.doc
                    ),
                    format!("declare it `{decl}`"),
                ));
            }
            if a.access == Access::ReadOnly && !is_const {
                return Err(sig(
                    "is read-only state the host keeps, but it is declared writable".into(),
                    format!("declare it `{decl}`"),
                ));
            }
            let writes = a.access == Access::Writable
                && !is_const
                && address == KernelArgAddressQualifier::Global;
            out.push((
                index,
                name,
                Binding::Abi {
                    slot: a.slot,
                    writes,
                },
            ));
            continue;
        }
        let ty = ParamType::from_type_name(&type_name)
            .filter(|_| address == KernelArgAddressQualifier::Private);
        let cannot_pass = || {
            sig(
                format!("a parameter of type {type_name}, which the host cannot pass"),
                "declare parameters by value as float, int, uint or float4".into(),
            )
        };
        // A type no value could fill (`__local`, images, double, …) is said first (issue
        // 24); a `__global` pointer is more likely a misspelt ABI name, said below.
        let global = matches!(
            address,
            KernelArgAddressQualifier::Global | KernelArgAddressQualifier::Constant
        );
        if ty.is_none() && (!global || type_name.contains("image")) {
            return Err(cannot_pass());
        }
        let Some(value) = spec.params.get(&name) else {
            let params: Vec<&str> = spec.params.keys().map(String::as_str).collect();
            return Err(sig(
                format!(
                    "is neither an ABI name nor a scene parameter (params given: {})",
                    if params.is_empty() {
                        "none".to_string()
                    } else {
                        params.join(", ")
                    }
                ),
                format!(
                    "rename it to an ABI name below, or give it a value: params = {{ {name} = … }}"
                ),
            ));
        };
        let Some(ty) = ty else {
            return Err(cannot_pass());
        };
        set_param(kernel, index, ty, value).map_err(|(problem, fix)| {
            UserKernelError::Param(Box::new(ParamError {
                path: path.into(),
                entry: entry.into(),
                name: name.clone(),
                value: value.to_string(),
                problem,
                fix,
            }))
        })?;
        out.push((index, name, Binding::Param(ty)));
    }
    for (k, v) in &spec.params {
        if !out.iter().any(|(_, n, _)| n == k) {
            return Err(UserKernelError::Param(Box::new(ParamError {
                path: path.into(),
                entry: entry.into(),
                name: k.clone(),
                value: v.to_string(),
                problem: "no argument of the kernel has this name".into(),
                fix: format!(
                    "add `const float {k}` (or int/uint/float4) to {entry}'s arguments, or drop it"
                ),
            })));
        }
    }
    Ok(out)
}

/// Sets a parameter argument; `Err((problem, fix))` when the value does not fit the type.
fn set_param(
    kernel: &Kernel,
    index: u32,
    ty: ParamType,
    v: &ParamValue,
) -> Result<(), (String, String)> {
    let cl = |r: Result<(), core::Error>| {
        r.map_err(|e| (format!("OpenCL refused it: {e}"), "report this".to_string()))
    };
    let finite = |x: f64| {
        if x.is_finite() && x.abs() <= f32::MAX as f64 {
            Ok(x as f32)
        } else {
            Err((
                "not a finite float32".to_string(),
                "give a finite number".to_string(),
            ))
        }
    };
    match (ty, v) {
        (ParamType::Float, ParamValue::Float(x)) => {
            cl(set_at(kernel, index, Arg::Float(finite(*x)?)))
        }
        (ParamType::Float, ParamValue::Int(i)) => cl(set_at(kernel, index, Arg::Float(*i as f32))),
        (ParamType::Int, ParamValue::Int(i)) => {
            let x = i32::try_from(*i).map_err(|_| {
                (
                    "outside int's range".to_string(),
                    "give −2147483648 … 2147483647".to_string(),
                )
            })?;
            cl(set_at(kernel, index, Arg::Int(x)))
        }
        (ParamType::Uint, ParamValue::Int(i)) => {
            let x = u32::try_from(*i).map_err(|_| {
                (
                    "outside uint's range".to_string(),
                    "give 0 … 4294967295".to_string(),
                )
            })?;
            cl(set_at(kernel, index, Arg::Uint(x)))
        }
        (ParamType::Float4, ParamValue::Vector(v)) if (1..=4).contains(&v.len()) => {
            let mut a = [0f32; 4];
            for (k, x) in v.iter().enumerate() {
                a[k] = finite(*x)?;
            }
            cl(set_at(kernel, index, Arg::Float4(a)))
        }
        (ParamType::Int | ParamType::Uint, ParamValue::Float(_)) => Err((
            "the argument is an integer".into(),
            "write a whole number without a decimal point, e.g. 3".into(),
        )),
        (ParamType::Float4, _) => Err((
            "the argument is a float4".into(),
            "give 1 to 4 numbers, e.g. [0.0, 1.0, 0.0]".into(),
        )),
        (_, ParamValue::Vector(_)) => {
            Err(("the argument is a scalar".into(), "give one number".into()))
        }
    }
}

/// Whether two paths name the same file (canonical when both exist).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn source_names_the_file_and_keeps_line_numbers() {
        let s = prepare_source(
            Path::new("k/a.cl"),
            "#include \"pbrcl_user.h\"\n__kernel void f() {}\n",
        );
        let after = s
            .split("#line 1 \"k/a.cl\"\n")
            .nth(1)
            .expect("a #line directive");
        assert_eq!(
            after.lines().next(),
            Some(""),
            "the include line is blanked, not removed"
        );
        assert_eq!(after.lines().nth(1), Some("__kernel void f() {}"));
        assert!(s.starts_with(HEADER));
    }

    #[test]
    fn a_log_without_line_directives_is_mapped() {
        let offset = HEADER.lines().count() + 2;
        let log = format!(
            "<source>:{}:5: error: use of undeclared identifier 'x'",
            offset + 7
        );
        assert_eq!(
            map_log(&log, Path::new("k/a.cl")),
            "k/a.cl:7:5: error: use of undeclared identifier 'x'"
        );
        assert_eq!(
            map_log("k/a.cl:3:1: error: e", Path::new("k/a.cl")),
            "k/a.cl:3:1: error: e"
        );
    }
}
