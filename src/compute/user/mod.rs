//! User kernels (issue 12): a user's OpenCL C file runs every frame on an actor's shared
//! position/normal buffers, bound by argument NAME to a versioned ABI ([`abi`],
//! docs/USER_KERNELS.md, `kernels/pbrcl_user.h`).
//!
//! * [`UserProgram::build`] builds one file (`-cl-kernel-arg-info`, `PBRCL_ABI` defined, the
//!   header inlined, a `#line` so the compiler's log names the user's file:line) and checks
//!   the entry's signature against the ABI and the scene's params; every refusal says which
//!   argument, why, and lists the ABI.
//! * [`UserStages`] runs several of them in order on one mesh, inside the caller's
//!   acquire/release bracket: snapshot → each kernel (→ normals when asked) → a scan for
//!   NaN/Inf and the field's range → on a bad value, the snapshot restored and that kernel
//!   stopped (the last good state stays on screen; no NaN reaches GL) → the field packed
//!   into `normals.w` (the renderer's colour map reads it there) → the UV-seam gather.
//!   A kernel slower than its `max_ms` is stopped too. Buffers are made only for the ABI
//!   names some kernel uses.

pub mod abi;

use std::collections::BTreeMap;
use std::ffi::CString;
use std::path::{Path, PathBuf};

use ocl::core::{
    self, ArgVal, Event, Kernel, KernelArgAddressQualifier, KernelArgInfo, KernelArgInfoResult,
    Mem, MemFlags, Program,
};

use crate::compute::{Chain, ClContext, ComputeError};
use crate::mesh::Topology;
use abi::{Access, ParamType, Slot};

/// The header users `#include`; the host inlines it (the binary carries no kernels folder).
pub const HEADER: &str = include_str!("../../../kernels/pbrcl_user.h");
/// The host's helper kernels (scan, pack).
const SUPPORT: &str = include_str!("../../../kernels/user_support.cl");
/// Work-group size of `pbrcl_scan` (its `reqd_work_group_size`): the chain's, which it
/// launches every client kernel with.
const SCAN_GROUP: usize = crate::compute::chain::WORK_GROUP;
/// The default `max_ms`: a kernel slower than this a frame is stopped.
pub const DEFAULT_MAX_MS: f64 = 1000.0;
/// A frame still running after this many times its kernels' `max_ms` (+ 1 s) is hung.
pub const HANG_FACTOR: f64 = 10.0;

/// One `[[actor.compute]]` table (or `--kernel FILE`), validated by the scene loader.
#[derive(Clone, Debug, PartialEq)]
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
        }
    }
}

/// A parameter's value as the scene wrote it.
#[derive(Clone, Debug, PartialEq)]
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

/// `NAME=VALUE` from a command line: an integer, a number, or `x,y,z[,w]` for a float4.
pub fn parse_param(arg: &str) -> Result<(String, ParamValue), String> {
    let (name, value) = arg.split_once('=').ok_or_else(|| {
        format!("--param {arg}: expected NAME=VALUE\n  fix: e.g. --param cotangent=1")
    })?;
    let number = |s: &str| -> Result<f64, String> {
        match s.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(format!(
                "--param {arg}: \"{s}\" is not a finite number\n  fix: e.g. --param rate=0.5"
            )),
        }
    };
    let v = if value.contains(',') {
        let v: Vec<f64> = value.split(',').map(number).collect::<Result<_, _>>()?;
        if v.len() > 4 {
            return Err(format!(
                "--param {arg}: at most 4 components (a float4)\n  fix: e.g. --param axis=0,1,0"
            ));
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
    /// A frame that did not finish in [`HANG_FACTOR`] × `max_ms` + 1 s.
    #[error("{path}: kernel {entry} has run for {seconds:.1} s on frame {frame} and has not finished; OpenCL cannot stop a running kernel, so this run ends here\n  fix: look for a loop that never ends (or raise max_ms if it is only slow)")]
    Hung {
        path: String,
        entry: String,
        seconds: f64,
        frame: u32,
    },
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
    /// The entry kernel's name.
    pub entry: String,
    // The program stays alive with its kernel.
    _program: Program,
    kernel: Kernel,
    args: Vec<(u32, String, Binding)>,
}

impl UserProgram {
    /// Reads, builds and checks `spec`'s file on `cl`.
    pub fn build(cl: &ClContext, spec: &UserKernelSpec) -> Result<UserProgram, UserKernelError> {
        let path = spec.path.display().to_string();
        let text = std::fs::read_to_string(&spec.path).map_err(|source| UserKernelError::Read {
            path: path.clone(),
            source,
        })?;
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
        let args = bind_arguments(&kernel, &path, &entry, spec)?;
        Ok(UserProgram {
            spec: spec.clone(),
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

/// The text handed to the compiler: the ABI header, then `#line 1 "FILE"` so diagnostics
/// name the user's file and line, then the file with its `#include "pbrcl_user.h"` lines
/// blanked (the header is already in; blank, so the line numbers stay).
pub fn prepare_source(path: &Path, text: &str) -> String {
    let mut s = String::with_capacity(HEADER.len() + text.len() + 64);
    s.push_str(HEADER);
    let name = path
        .display()
        .to_string()
        .replace('\\', "/")
        .replace('"', "'");
    s.push_str(&format!("\n#line 1 \"{name}\"\n"));
    for line in text.lines() {
        let t = line.trim_start();
        let is_header = t.starts_with('#')
            && t[1..].trim_start().starts_with("include")
            && t.contains("pbrcl_user.h");
        if !is_header {
            s.push_str(line);
        }
        s.push('\n');
    }
    s
}

/// The compiler's log with the header's lines out of the way: diagnostics already name the
/// user's file through `#line`; a driver that ignores it prints `<source>:N` or similar,
/// which is rewritten to FILE:(N − header lines).
pub fn map_log(log: &str, path: &Path) -> String {
    let offset = HEADER.lines().count() + 2;
    let name = path.display().to_string();
    let mut out = String::new();
    for line in log.trim_end_matches('\0').lines() {
        let mut mapped = None;
        for prefix in ["<source>:", "<kernel>:", "input.cl:", "<built-in>:"] {
            if let Some(rest) = line.strip_prefix(prefix) {
                let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
                if let Ok(n) = digits.parse::<usize>() {
                    if n > offset {
                        mapped = Some(format!("{name}:{}{}", n - offset, &rest[digits.len()..]));
                    }
                }
            }
        }
        out.push_str(&mapped.unwrap_or_else(|| line.to_string()));
        out.push('\n');
    }
    out.trim_end().to_string()
}

/// Checks each argument of `kernel` against the ABI and `spec.params`, sets the params.
fn bind_arguments(
    kernel: &Kernel,
    path: &str,
    entry: &str,
    spec: &UserKernelSpec,
) -> Result<Vec<(u32, String, Binding)>, UserKernelError> {
    let n = match core::get_kernel_info(kernel, core::KernelInfo::NumArgs)? {
        core::KernelInfoResult::NumArgs(n) => n,
        _ => 0,
    };
    let mut out = Vec::with_capacity(n as usize);
    for index in 0..n {
        let info = |what| core::get_kernel_arg_info(kernel, index, what, None);
        let name = match info(KernelArgInfo::Name)? {
            KernelArgInfoResult::Name(s) => s.trim_end_matches('\0').to_string(),
            _ => String::new(),
        };
        let type_name = match info(KernelArgInfo::TypeName)? {
            KernelArgInfoResult::TypeName(s) => abi::normalise_type(&s),
            _ => String::new(),
        };
        let address = match info(KernelArgInfo::AddressQualifier)? {
            KernelArgInfoResult::AddressQualifier(a) => a,
            _ => KernelArgAddressQualifier::Private,
        };
        let is_const = match info(KernelArgInfo::TypeQualifier)? {
            KernelArgInfoResult::TypeQualifier(q) => {
                q.contains(core::KernelArgTypeQualifier::CONST)
            }
            _ => false,
        };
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
        let Some(ty) = ParamType::from_type_name(&type_name)
            .filter(|_| address == KernelArgAddressQualifier::Private)
        else {
            return Err(sig(
                format!("a parameter of type {type_name}, which the host cannot pass"),
                "declare parameters by value as float, int, uint or float4".into(),
            ));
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
        (ParamType::Float, ParamValue::Float(x)) => cl(core::set_kernel_arg(
            kernel,
            index,
            ArgVal::scalar(&finite(*x)?),
        )),
        (ParamType::Float, ParamValue::Int(i)) => cl(core::set_kernel_arg(
            kernel,
            index,
            ArgVal::scalar(&(*i as f32)),
        )),
        (ParamType::Int, ParamValue::Int(i)) => {
            let x = i32::try_from(*i).map_err(|_| {
                (
                    "outside int's range".to_string(),
                    "give −2147483648 … 2147483647".to_string(),
                )
            })?;
            cl(core::set_kernel_arg(kernel, index, ArgVal::scalar(&x)))
        }
        (ParamType::Uint, ParamValue::Int(i)) => {
            let x = u32::try_from(*i).map_err(|_| {
                (
                    "outside uint's range".to_string(),
                    "give 0 … 4294967295".to_string(),
                )
            })?;
            cl(core::set_kernel_arg(kernel, index, ArgVal::scalar(&x)))
        }
        (ParamType::Float4, ParamValue::Vector(v)) if (1..=4).contains(&v.len()) => {
            let mut a = [0f32; 4];
            for (k, x) in v.iter().enumerate() {
                a[k] = finite(*x)?;
            }
            cl(core::set_kernel_arg(
                kernel,
                index,
                ArgVal::vector(&ocl::prm::Float4::new(a[0], a[1], a[2], a[3])),
            ))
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

/// The mesh the stages run on, welded, in the chain's (= the shared buffers') order.
pub struct StageMesh<'a> {
    /// Welded positions (xyz, w) as the buffers hold them: the rest state.
    pub positions: &'a [[f32; 4]],
    /// Welded normals as the buffers hold them.
    pub normals: &'a [[f32; 4]],
    pub triangles: &'a [[u32; 3]],
    /// The full 1-ring and vertex→face CSRs of `triangles`.
    pub topology: &'a Topology,
}

/// The clock a frame runs at.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Clock {
    pub frame: u32,
    pub time: f32,
    pub dt: f32,
}

impl Clock {
    /// Frame `frame` at a fixed 60 Hz (headless runs: reproducible).
    pub fn fixed(frame: u32) -> Clock {
        Clock {
            frame,
            time: frame as f32 / 60.0,
            dt: 1.0 / 60.0,
        }
    }
}

/// Why a kernel was stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum Stopped {
    /// It wrote NaN/Inf at `vertex` (the frame was rolled back).
    NonFinite { vertex: u32 },
    /// One launch took `ms` > `max_ms`.
    TooSlow { ms: f64, max_ms: f64 },
    /// A rebuild failed; the previous program keeps running (not stopped).
    Launch(String),
}

/// A stopped kernel: which, why, as the message the user sees.
#[derive(Clone, Debug, PartialEq)]
pub struct StageFailure {
    pub stage: usize,
    pub why: Stopped,
    pub message: String,
}

/// What one frame did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameReport {
    /// CL-event ms of each running kernel (entry name, ms), in order.
    pub kernel_ms: Vec<(String, f64)>,
    /// CL-event ms of the host's own work: snapshots, normals, scans, pack, seams.
    pub support_ms: f64,
    /// Kernels stopped this frame.
    pub failures: Vec<StageFailure>,
    /// The field's range this frame (finite min, max), when a kernel has a field.
    pub field_range: Option<[f32; 2]>,
}

impl FrameReport {
    pub fn kernels_total_ms(&self) -> f64 {
        self.kernel_ms.iter().map(|(_, m)| m).sum()
    }
}

/// One stage: the program that runs and whether it was stopped.
struct Stage {
    program: UserProgram,
    /// The entry's name for the chain's profile (interned: `Stage::External` is `'static`).
    profile_name: &'static str,
    stopped: Option<StageFailure>,
}

/// Buffers the host makes for the ABI names in use (and for its own checks); the CSRs and
/// faces are the chain's.
#[derive(Default)]
struct Owned {
    field: Option<Mem>,
    positions_prev: Option<Mem>,
    normals_prev: Option<Mem>,
    field_prev: Option<Mem>,
    rest_positions: Option<Mem>,
    rest_normals: Option<Mem>,
    scan_range: Vec<Mem>,
    scan_bad: Vec<Mem>,
}

/// The host's helper kernels (kernels/user_support.cl).
struct Support {
    _program: Program,
    scan: Kernel,
    pack: Kernel,
    copy4: Kernel,
    copy1: Kernel,
}

/// Names of the helper launches in the chain's profile ([`Timings::external_ms`]).
const SNAPSHOT: &str = "pbrcl_snapshot";
const SCAN: &str = "pbrcl_scan";
const RESTORE: &str = "pbrcl_restore";
const PACK: &str = "pbrcl_pack_field";

/// The user kernels of one mesh, run in order as stages of its [`Chain`]; see the module
/// docs.
pub struct UserStages {
    stages: Vec<Stage>,
    owned: Owned,
    support: Support,
    /// Host copies the rest buffers are made from on demand.
    rest_positions: Vec<[f32; 4]>,
    rest_normals: Vec<[f32; 4]>,
    topology: Topology,
    triangles: Vec<[u32; 3]>,
    welded: usize,
    /// The last good frame's field range (kept through a rolled-back frame).
    last_range: Option<[f32; 2]>,
}

impl UserStages {
    /// Builds every kernel of `specs` on `chain`'s context (the first failure is returned,
    /// nothing runs). `chain` must keep its vertices in `mesh`'s order (csr layout, or a
    /// shared chain).
    pub fn new(
        chain: &Chain,
        mesh: &StageMesh,
        specs: &[UserKernelSpec],
    ) -> Result<UserStages, UserKernelError> {
        let welded = mesh.positions.len();
        if chain.vertex_count() != welded || chain.face_count() != mesh.triangles.len() {
            return Err(UserKernelError::Entry {
                path: "(mesh)".into(),
                problem: format!(
                    "the chain has {} vertices and {} faces, the mesh {welded} and {}",
                    chain.vertex_count(),
                    chain.face_count(),
                    mesh.triangles.len()
                ),
                fix: "make the stages from the mesh the chain was made from".into(),
            });
        }
        let cl = chain.cl();
        let mut s = UserStages {
            stages: Vec::new(),
            owned: Owned::default(),
            support: build_support(cl)?,
            rest_positions: mesh.positions.to_vec(),
            rest_normals: mesh.normals.to_vec(),
            topology: mesh.topology.clone(),
            triangles: mesh.triangles.to_vec(),
            welded,
            last_range: None,
        };
        for spec in specs {
            let program = UserProgram::build(cl, spec)?;
            s.stages.push(Stage {
                profile_name: intern(&program.entry),
                program,
                stopped: None,
            });
        }
        Ok(s)
    }

    /// The specs, in order.
    pub fn specs(&self) -> Vec<&UserKernelSpec> {
        self.stages.iter().map(|s| &s.program.spec).collect()
    }

    /// The entry names, in order.
    pub fn entries(&self) -> Vec<String> {
        self.stages
            .iter()
            .map(|s| s.program.entry.clone())
            .collect()
    }

    /// Why each stage is stopped (`None`: running).
    pub fn stopped(&self) -> Vec<Option<&StageFailure>> {
        self.stages.iter().map(|s| s.stopped.as_ref()).collect()
    }

    /// Whether some kernel names the field (so the renderer should colour it).
    pub fn has_field(&self) -> bool {
        self.stages
            .iter()
            .any(|s| s.program.uses(Slot::Field) || s.program.uses(Slot::FieldPrev))
    }

    /// Rebuilds stage `k` from its file. On success it replaces the program and runs again
    /// (a stop is cleared); on failure the previous program keeps running and the error
    /// (with the compiler log) is returned.
    pub fn rebuild(&mut self, cl: &ClContext, k: usize) -> Result<(), UserKernelError> {
        let spec = self.stages[k].program.spec.clone();
        let program = UserProgram::build(cl, &spec)?;
        self.stages[k] = Stage {
            profile_name: intern(&program.entry),
            program,
            stopped: None,
        };
        Ok(())
    }

    /// Indices of the stages whose file is `path`.
    pub fn stages_of(&self, path: &Path) -> Vec<usize> {
        self.stages
            .iter()
            .enumerate()
            .filter(|(_, s)| same_file(&s.program.spec.path, path))
            .map(|(k, _)| k)
            .collect()
    }

    /// Device bytes the stages allocated beyond the chain's buffers.
    pub fn device_bytes(&self) -> u64 {
        let o = &self.owned;
        [
            &o.field,
            &o.positions_prev,
            &o.normals_prev,
            &o.field_prev,
            &o.rest_positions,
            &o.rest_normals,
        ]
        .into_iter()
        .flatten()
        .chain(o.scan_range.iter())
        .chain(o.scan_bad.iter())
        .map(crate::compute::buffers::mem_size)
        .sum()
    }

    /// Runs one frame on `chain`'s current positions and normals (on a shared chain, the GL
    /// buffers; the caller has acquired them and made the chain wait for the acquire), as
    /// stages of the chain: snapshot → each kernel (→ the chain's normals) → scan, then,
    /// once they are done, a rollback if a scan found NaN/Inf, the field packed into
    /// `normals.w` and the chain's publish (seams). Returns with the queue finished; the
    /// chain's timings hold every launch (`Timings::external_ms` by name).
    pub fn run_frame(
        &mut self,
        chain: &mut Chain,
        clock: Clock,
    ) -> Result<FrameReport, UserKernelError> {
        let mut report = FrameReport::default();
        let running: Vec<usize> = (0..self.stages.len())
            .filter(|&k| self.stages[k].stopped.is_none())
            .collect();
        chain.clear_timings();
        if running.is_empty() {
            chain.finish()?;
            report.field_range = self.owned.field.as_ref().and(self.last_range);
            return Ok(report);
        }
        self.ensure_buffers(chain, &running)?;
        let n = self.welded;
        self.snapshot(chain)?;
        for (slot, &k) in running.iter().enumerate() {
            self.bind_frame(k, chain, clock)?;
            let st = &self.stages[k];
            chain.enqueue_external(st.profile_name, &st.program.kernel, n)?;
            if st.program.spec.normals_after {
                chain.recompute_normals()?;
            }
            self.scan(chain, slot)?;
        }
        self.wait_or_hang(chain, &running, clock)?;
        // The user launches' times, in launch order (the helpers have their own names).
        let user_ms: Vec<f64> = chain
            .timings()
            .external_ms
            .iter()
            .filter(|(name, _)| ![SNAPSHOT, SCAN, RESTORE, PACK].contains(name))
            .map(|(_, ms)| *ms)
            .collect();
        // The first stage whose scan found a bad value: roll the frame back, stop it.
        let groups = n.div_ceil(SCAN_GROUP).max(1);
        let q = &chain.cl().queue;
        let mut rolled_back = false;
        let mut last_range = None;
        for (slot, &k) in running.iter().enumerate() {
            let mut bad = vec![0u32; groups];
            let mut range = vec![0f32; 2 * groups];
            // SAFETY: blocking reads of buffers of exactly `groups` u32 / float2 elements,
            // after the queue finished.
            unsafe {
                core::enqueue_read_buffer(
                    q,
                    &self.owned.scan_bad[slot],
                    true,
                    0,
                    &mut bad,
                    None::<&Event>,
                    None::<&mut Event>,
                )?;
                core::enqueue_read_buffer(
                    q,
                    &self.owned.scan_range[slot],
                    true,
                    0,
                    &mut range,
                    None::<&Event>,
                    None::<&mut Event>,
                )?;
            }
            if let Some(&v) = bad.iter().filter(|&&b| b != u32::MAX).min() {
                let p = &self.stages[k].program;
                let message = format!(
                    "{}: kernel {} wrote NaN or Inf at vertex {v} (frame {}); the frame was undone and the kernel stopped\n  fix: guard the division or sqrt that produced it, then save the file to reload",
                    p.spec.path.display(),
                    p.entry,
                    clock.frame
                );
                let f = StageFailure {
                    stage: k,
                    why: Stopped::NonFinite { vertex: v },
                    message,
                };
                self.stages[k].stopped = Some(f.clone());
                report.failures.push(f);
                rolled_back = true;
                break;
            }
            let lo = range
                .iter()
                .step_by(2)
                .fold(f32::INFINITY, |a, &x| a.min(x));
            let hi = range
                .iter()
                .skip(1)
                .step_by(2)
                .fold(f32::NEG_INFINITY, |a, &x| a.max(x));
            last_range = (lo <= hi).then_some([lo, hi]);
        }
        for (&k, &ms) in running.iter().zip(&user_ms) {
            let p = &self.stages[k].program;
            report.kernel_ms.push((p.entry.clone(), ms));
            if ms > p.spec.max_ms && self.stages[k].stopped.is_none() {
                let message = format!(
                    "{}: kernel {} took {ms:.1} ms, more than max_ms = {} (frame {}); it was stopped, its last frame kept\n  fix: do less a frame, or raise max_ms in its [[actor.compute]] table",
                    p.spec.path.display(),
                    p.entry,
                    crate::params::num(p.spec.max_ms),
                    clock.frame
                );
                let f = StageFailure {
                    stage: k,
                    why: Stopped::TooSlow {
                        ms,
                        max_ms: p.spec.max_ms,
                    },
                    message,
                };
                self.stages[k].stopped = Some(f.clone());
                report.failures.push(f);
            }
        }
        let before = total_ms(chain.timings()) - user_ms.iter().sum::<f64>();
        chain.clear_timings();
        if rolled_back {
            self.restore(chain)?;
        } else if self.owned.field.is_some() {
            self.last_range = last_range;
        }
        report.field_range = self.owned.field.as_ref().and(self.last_range);
        self.publish(chain)?;
        chain.finish()?;
        report.support_ms = before + total_ms(chain.timings());
        Ok(report)
    }

    /// Waits for the frame; a frame still running after [`HANG_FACTOR`] × the kernels'
    /// `max_ms` (+ 1 s) is an error naming the kernel: OpenCL cannot stop a launched
    /// kernel, so the caller can only give up (the CLI exits). Then the chain's finish.
    fn wait_or_hang(
        &self,
        chain: &mut Chain,
        running: &[usize],
        clock: Clock,
    ) -> Result<(), UserKernelError> {
        core::flush(&chain.cl().queue)?;
        let budget_ms: f64 = running
            .iter()
            .map(|&k| self.stages[k].program.spec.max_ms)
            .sum::<f64>()
            * HANG_FACTOR
            + 1000.0;
        let start = std::time::Instant::now();
        let mut pause = std::time::Duration::from_micros(20);
        if let Some(last) = chain.last_event().cloned() {
            while !core::event_is_complete(&last)? {
                if start.elapsed().as_secs_f64() * 1e3 > budget_ms {
                    // The chain's profile does not say which launch is running: the first
                    // stage, unless it is alone (the message names the file to look at).
                    let k = running[0];
                    let p = &self.stages[k].program;
                    let names: Vec<&str> = running
                        .iter()
                        .map(|&k| self.stages[k].program.entry.as_str())
                        .collect();
                    return Err(UserKernelError::Hung {
                        path: p.spec.path.display().to_string(),
                        entry: names.join(" → "),
                        seconds: start.elapsed().as_secs_f64(),
                        frame: clock.frame,
                    });
                }
                std::thread::sleep(pause);
                pause = (pause * 2).min(std::time::Duration::from_millis(10));
            }
        }
        chain.finish()?;
        Ok(())
    }

    /// Makes the buffers the running stages name, the snapshots their writes need, and
    /// the chain's CSRs where a kernel names them.
    fn ensure_buffers(
        &mut self,
        chain: &mut Chain,
        running: &[usize],
    ) -> Result<(), UserKernelError> {
        let n = self.welded;
        let mut need = std::collections::HashSet::new();
        let mut normals_after = false;
        for &k in running {
            let p = &self.stages[k].program;
            for (s, w) in p.slots() {
                need.insert(s);
                if w {
                    need.insert(match s {
                        Slot::Positions => Slot::PositionsPrev,
                        Slot::Normals => Slot::NormalsPrev,
                        _ => Slot::FieldPrev,
                    });
                }
            }
            normals_after |= p.spec.normals_after;
        }
        if need.contains(&Slot::FieldPrev) {
            need.insert(Slot::Field);
        }
        if normals_after {
            need.insert(Slot::NormalsPrev);
        }
        let csr_named = [
            Slot::RingOffsets,
            Slot::RingNeighbours,
            Slot::VfOffsets,
            Slot::VfFaces,
            Slot::Faces,
        ]
        .iter()
        .any(|s| need.contains(s));
        if csr_named {
            chain.upload_topology(&self.topology, &self.triangles)?;
        }
        let ctx = &chain.cl().context;
        let o = &mut self.owned;
        let rw = core::MEM_READ_WRITE;
        let ro = MemFlags::new().read_only();
        let flat4 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let empty = |len: usize| -> Result<Mem, UserKernelError> {
            // SAFETY: no host pointer; `len` ≥ 1 floats.
            Ok(unsafe { core::create_buffer::<_, f32>(ctx, rw, len.max(1), None)? })
        };
        if need.contains(&Slot::Field) && o.field.is_none() {
            o.field = Some(crate::compute::buffers::upload(ctx, rw, &vec![0f32; n])?);
        }
        if need.contains(&Slot::FieldPrev) && o.field_prev.is_none() {
            o.field_prev = Some(empty(n)?);
        }
        if need.contains(&Slot::PositionsPrev) && o.positions_prev.is_none() {
            o.positions_prev = Some(empty(4 * n)?);
        }
        if need.contains(&Slot::NormalsPrev) && o.normals_prev.is_none() {
            o.normals_prev = Some(empty(4 * n)?);
        }
        if need.contains(&Slot::RestPositions) && o.rest_positions.is_none() {
            o.rest_positions = Some(crate::compute::buffers::upload(
                ctx,
                ro,
                &flat4(&self.rest_positions),
            )?);
        }
        if need.contains(&Slot::RestNormals) && o.rest_normals.is_none() {
            o.rest_normals = Some(crate::compute::buffers::upload(
                ctx,
                ro,
                &flat4(&self.rest_normals),
            )?);
        }
        let groups = n.div_ceil(SCAN_GROUP).max(1);
        while o.scan_range.len() < running.len() {
            o.scan_range.push(empty(2 * groups)?);
            // SAFETY: no host pointer; `groups` u32s.
            o.scan_bad
                .push(unsafe { core::create_buffer::<_, u32>(ctx, rw, groups, None)? });
        }
        Ok(())
    }

    /// Sets stage `k`'s ABI arguments for this frame.
    fn bind_frame(&self, k: usize, chain: &Chain, clock: Clock) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let p = &self.stages[k].program;
        let t = chain.topology();
        let csr = t.csr();
        let missing = |what: &'static str| {
            UserKernelError::Cl(core::Error::from(format!(
                "the chain has no {what} (upload_topology)"
            )))
        };
        for (index, _, b) in &p.args {
            let Binding::Abi { slot, .. } = b else {
                continue;
            };
            let kernel = &p.kernel;
            let set_mem = |m: Option<&Mem>, what: &'static str| -> Result<(), UserKernelError> {
                let m = m.ok_or_else(|| missing(what))?;
                core::set_kernel_arg(kernel, *index, ArgVal::mem(m))?;
                Ok(())
            };
            let set = |v: ArgVal| -> Result<(), UserKernelError> {
                core::set_kernel_arg(kernel, *index, v)?;
                Ok(())
            };
            match slot {
                Slot::Positions => set_mem(Some(chain.current_positions()), "positions")?,
                Slot::Normals => set_mem(Some(chain.normals_buffer()), "normals")?,
                Slot::Field => set_mem(o.field.as_ref(), "field")?,
                Slot::PositionsPrev => set_mem(o.positions_prev.as_ref(), "positions_prev")?,
                Slot::NormalsPrev => set_mem(o.normals_prev.as_ref(), "normals_prev")?,
                Slot::FieldPrev => set_mem(o.field_prev.as_ref(), "field_prev")?,
                Slot::RestPositions => set_mem(o.rest_positions.as_ref(), "rest_positions")?,
                Slot::RestNormals => set_mem(o.rest_normals.as_ref(), "rest_normals")?,
                Slot::RingOffsets => set_mem(csr.map(|c| c.0), "1-ring CSR")?,
                Slot::RingNeighbours => set_mem(csr.map(|c| c.1), "1-ring CSR")?,
                Slot::VfOffsets => set_mem(t.face_offsets.as_ref(), "vertex→face CSR")?,
                Slot::VfFaces => set_mem(t.faces.as_ref(), "vertex→face CSR")?,
                Slot::Faces => set_mem(t.triangles.as_ref(), "faces")?,
                Slot::VertexCount => set(ArgVal::scalar(&(self.welded as u32)))?,
                Slot::FaceCount => set(ArgVal::scalar(&(self.triangles.len() as u32)))?,
                Slot::Frame => set(ArgVal::scalar(&clock.frame))?,
                Slot::Time => set(ArgVal::scalar(&clock.time))?,
                Slot::Dt => set(ArgVal::scalar(&clock.dt))?,
            }
        }
        Ok(())
    }

    /// Enqueues a copy of `len` words from `src` to `dst` as a chain stage named `name`.
    fn copy(
        &self,
        chain: &mut Chain,
        name: &'static str,
        src: &Mem,
        dst: &Mem,
        vec4: bool,
    ) -> Result<(), UserKernelError> {
        let k = if vec4 {
            &self.support.copy4
        } else {
            &self.support.copy1
        };
        core::set_kernel_arg(k, 0, ArgVal::mem(src))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(dst))?;
        core::set_kernel_arg(k, 2, ArgVal::scalar(&(self.welded as u32)))?;
        chain.enqueue_external(name, k, self.welded)?;
        Ok(())
    }

    /// Copies the current state into the _prev buffers that exist.
    fn snapshot(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let (pos, nrm) = (
            chain.current_positions().clone(),
            chain.normals_buffer().clone(),
        );
        if let Some(p) = &o.positions_prev {
            self.copy(chain, SNAPSHOT, &pos, p, true)?;
        }
        if let Some(p) = &o.normals_prev {
            self.copy(chain, SNAPSHOT, &nrm, p, true)?;
        }
        if let (Some(f), Some(fp)) = (&o.field, &o.field_prev) {
            self.copy(chain, SNAPSHOT, f, fp, false)?;
        }
        Ok(())
    }

    /// Puts the snapshot back (a kernel wrote NaN/Inf).
    fn restore(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let (pos, nrm) = (
            chain.current_positions().clone(),
            chain.normals_buffer().clone(),
        );
        if let Some(p) = &o.positions_prev {
            self.copy(chain, RESTORE, p, &pos, true)?;
        }
        if let Some(p) = &o.normals_prev {
            self.copy(chain, RESTORE, p, &nrm, true)?;
        }
        if let (Some(f), Some(fp)) = (&o.field, &o.field_prev) {
            self.copy(chain, RESTORE, fp, f, false)?;
        }
        Ok(())
    }

    /// The scan after a stage, into its slot's buffers.
    fn scan(&self, chain: &mut Chain, slot: usize) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let k = &self.support.scan;
        let pos = chain.current_positions().clone();
        let field = o.field.as_ref();
        core::set_kernel_arg(k, 0, ArgVal::mem(&pos))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(chain.normals_buffer()))?;
        // Without a field any buffer stands in; has_field = 0 keeps it unread.
        core::set_kernel_arg(k, 2, ArgVal::mem(field.unwrap_or(&pos)))?;
        core::set_kernel_arg(k, 3, ArgVal::scalar(&(self.welded as u32)))?;
        core::set_kernel_arg(k, 4, ArgVal::scalar(&(field.is_some() as u32)))?;
        core::set_kernel_arg(k, 5, ArgVal::mem(&o.scan_range[slot]))?;
        core::set_kernel_arg(k, 6, ArgVal::mem(&o.scan_bad[slot]))?;
        // The chain rounds the global size up to its work group, the scan's group size.
        chain.enqueue_external(SCAN, k, self.welded)?;
        Ok(())
    }

    /// The field into normals.w, then the chain's publish (the UV-seam gather).
    fn publish(&self, chain: &mut Chain) -> Result<(), UserKernelError> {
        if let Some(f) = &self.owned.field {
            let s = &self.support;
            core::set_kernel_arg(&s.pack, 0, ArgVal::mem(chain.normals_buffer()))?;
            core::set_kernel_arg(&s.pack, 1, ArgVal::mem(f))?;
            core::set_kernel_arg(&s.pack, 2, ArgVal::scalar(&(self.welded as u32)))?;
            chain.enqueue_external(PACK, &s.pack, self.welded)?;
        }
        chain.publish()?;
        Ok(())
    }
}

/// All the launches of a chain's timings, in ms.
fn total_ms(t: &crate::compute::Timings) -> f64 {
    let sum = |v: &[f64]| v.iter().sum::<f64>();
    sum(&t.laplacian_ms)
        + sum(&t.face_normals_ms)
        + sum(&t.vertex_normals_ms)
        + sum(&t.copy_back_ms)
        + sum(&t.seams_ms)
        + t.external_ms.iter().map(|e| e.1).sum::<f64>()
}

/// `name` as a `&'static str` for the chain's profile, leaked once per distinct name (a
/// hot-reloading session leaks one short string per kernel name it ever saw).
fn intern(name: &str) -> &'static str {
    use std::collections::HashSet;
    use std::sync::{Mutex, OnceLock};
    static NAMES: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut set = NAMES
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(s) = set.get(name) {
        return s;
    }
    let s: &'static str = Box::leak(name.to_string().into_boxed_str());
    set.insert(s);
    s
}

fn build_support(cl: &ClContext) -> Result<Support, UserKernelError> {
    let text = format!("// ---- kernels/user_support.cl\n{SUPPORT}");
    let opts = format!("-cl-std=CL1.2 -D PBRCL_SCAN_GROUP={SCAN_GROUP}");
    let program = crate::compute::program::build_text(cl, &text, &opts).map_err(|e| match e {
        crate::compute::ComputeError::Build { device, log } => UserKernelError::Build {
            path: "kernels/user_support.cl".into(),
            device,
            log,
        },
        other => UserKernelError::Compute(other),
    })?;
    Ok(Support {
        scan: core::create_kernel(&program, "pbrcl_scan")?,
        pack: core::create_kernel(&program, "pbrcl_pack_field")?,
        copy4: core::create_kernel(&program, "pbrcl_copy4")?,
        copy1: core::create_kernel(&program, "pbrcl_copy1")?,
        _program: program,
    })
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
