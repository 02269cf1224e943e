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
    self, ArgVal, CommandQueue, Event, Kernel, KernelArgAddressQualifier, KernelArgInfo,
    KernelArgInfoResult, Mem, MemFlags, ProfilingInfo, Program,
};

use crate::compute::smoother::{ClContext, KERNEL_SOURCES};
use abi::{Access, ParamType, Slot};

/// The header users `#include`; the host inlines it (the binary carries no kernels folder).
pub const HEADER: &str = include_str!("../../../kernels/pbrcl_user.h");
/// The host's helper kernels (scan, pack).
const SUPPORT: &str = include_str!("../../../kernels/user_support.cl");
/// Work-group size of `pbrcl_scan` (its `reqd_work_group_size`).
const SCAN_GROUP: usize = 64;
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

/// The mesh the stages run on, welded, in the shared buffers' order.
pub struct StageMesh<'a> {
    /// Welded positions (xyz, w) as the buffers hold them: the rest state.
    pub positions: &'a [[f32; 4]],
    /// Welded normals as the buffers hold them.
    pub normals: &'a [[f32; 4]],
    pub triangles: &'a [[u32; 3]],
    /// The welded position of each render vertex (seam copies after the welded ones).
    pub position_of: &'a [u32],
    /// Bounding-box diagonal, for the normals kernel's degenerate-face threshold.
    pub diagonal: f64,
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
    stopped: Option<StageFailure>,
}

/// Buffers the host makes for the ABI names in use (and for its own checks).
#[derive(Default)]
struct Owned {
    field: Option<Mem>,
    positions_prev: Option<Mem>,
    normals_prev: Option<Mem>,
    field_prev: Option<Mem>,
    rest_positions: Option<Mem>,
    rest_normals: Option<Mem>,
    ring_offsets: Option<Mem>,
    ring_neighbours: Option<Mem>,
    vf_offsets: Option<Mem>,
    vf_faces: Option<Mem>,
    faces: Option<Mem>,
    face_normals: Option<Mem>,
    seam_source: Option<Mem>,
    scan_range: Vec<Mem>,
    scan_bad: Vec<Mem>,
}

/// The helper kernels: normals (kernels/normals.cl), seams, scan, pack.
struct Support {
    _program: Program,
    face_normals: Kernel,
    vertex_normals: Kernel,
    gather_seams: Kernel,
    scan: Kernel,
    pack: Kernel,
}

/// The user kernels of one mesh, run in order; see the module docs.
pub struct UserStages {
    stages: Vec<Stage>,
    owned: Owned,
    support: Support,
    /// Host copies the device buffers are made from on demand.
    rest_positions: Vec<[f32; 4]>,
    rest_normals: Vec<[f32; 4]>,
    triangles: Vec<[u32; 3]>,
    topology: crate::mesh::Topology,
    seams: Vec<u32>,
    welded: usize,
    min_cross: f32,
    /// The last good frame's field range (kept through a rolled-back frame).
    last_range: Option<[f32; 2]>,
}

impl UserStages {
    /// Builds every kernel of `specs` (the first failure is returned, nothing runs) and the
    /// buffers they name.
    pub fn new(
        cl: &ClContext,
        mesh: &StageMesh,
        specs: &[UserKernelSpec],
    ) -> Result<UserStages, UserKernelError> {
        let welded = mesh.positions.len();
        let support = build_support(cl)?;
        let seams: Vec<u32> = mesh.position_of.get(welded..).unwrap_or_default().to_vec();
        let mut s = UserStages {
            stages: Vec::new(),
            owned: Owned::default(),
            support,
            rest_positions: mesh.positions.to_vec(),
            rest_normals: mesh.normals.to_vec(),
            triangles: mesh.triangles.to_vec(),
            topology: crate::mesh::Topology::build(welded, mesh.triangles),
            seams,
            welded,
            min_cross: crate::mesh::reference::min_cross(mesh.diagonal) as f32,
            last_range: None,
        };
        for spec in specs {
            let program = UserProgram::build(cl, spec)?;
            s.stages.push(Stage {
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

    /// Device bytes the stages allocated beyond the shared buffers.
    pub fn device_bytes(&self) -> u64 {
        let o = &self.owned;
        let mut total = 0u64;
        for m in [
            &o.field,
            &o.positions_prev,
            &o.normals_prev,
            &o.field_prev,
            &o.rest_positions,
            &o.rest_normals,
            &o.ring_offsets,
            &o.ring_neighbours,
            &o.vf_offsets,
            &o.vf_faces,
            &o.faces,
            &o.face_normals,
            &o.seam_source,
        ]
        .into_iter()
        .flatten()
        .chain(o.scan_range.iter())
        .chain(o.scan_bad.iter())
        {
            if let Ok(core::MemInfoResult::Size(s)) =
                core::get_mem_object_info(m, core::MemInfo::Size)
            {
                total += s as u64;
            }
        }
        total
    }

    /// Runs one frame on `positions`/`normals` (the shared buffers, acquired by the caller)
    /// after `wait`; blocks until done (the scan decides before GL may see anything).
    pub fn run_frame(
        &mut self,
        cl: &ClContext,
        positions: &Mem,
        normals: &Mem,
        wait: Option<&Event>,
        clock: Clock,
    ) -> Result<FrameReport, UserKernelError> {
        let q = &cl.queue;
        let mut report = FrameReport::default();
        let running: Vec<usize> = (0..self.stages.len())
            .filter(|&k| self.stages[k].stopped.is_none())
            .collect();
        if let Some(e) = wait {
            core::wait_for_event(e)?;
        }
        if running.is_empty() {
            return Ok(report);
        }
        self.ensure_buffers(cl, &running)?;
        let n = self.welded;
        let mut support: Vec<Event> = Vec::new();
        // Snapshot: the _prev buffers, also what a bad write restores.
        self.snapshot(q, positions, normals, &mut support)?;
        let mut launches: Vec<(usize, Event)> = Vec::new();
        for (slot_k, &k) in running.iter().enumerate() {
            self.bind_frame(k, positions, normals, clock)?;
            let mut ev = Event::null();
            // SAFETY: every argument was set (bind_frame) to a live buffer of the sizes the
            // ABI promises (welded vertices, faces); global size = welded vertices.
            unsafe {
                core::enqueue_kernel(
                    q,
                    &self.stages[k].program.kernel,
                    1,
                    None,
                    &[n.max(1), 1, 1],
                    None,
                    None::<&Event>,
                    Some(&mut ev),
                )?;
            }
            launches.push((k, ev));
            if self.stages[k].program.spec.normals_after {
                self.normals(q, positions, normals, &mut support)?;
            }
            self.scan(q, slot_k, positions, normals, &mut support)?;
        }
        self.wait_or_hang(q, &launches, support.last(), clock)?;
        // The first stage whose scan found a bad value: roll the frame back, stop it.
        let groups = n.div_ceil(SCAN_GROUP).max(1);
        let mut rolled_back = false;
        let mut last_range = None;
        for (slot_k, &(k, _)) in launches.iter().enumerate() {
            let mut bad = vec![0u32; groups];
            let mut range = vec![0f32; 2 * groups];
            // SAFETY: blocking reads of buffers of exactly `groups` elements.
            unsafe {
                core::enqueue_read_buffer(
                    q,
                    &self.owned.scan_bad[slot_k],
                    true,
                    0,
                    &mut bad,
                    None::<&Event>,
                    None::<&mut Event>,
                )?;
                core::enqueue_read_buffer(
                    q,
                    &self.owned.scan_range[slot_k],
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
        for (k, ev) in &launches {
            let ms = event_ms(ev)?;
            let p = &self.stages[*k].program;
            report.kernel_ms.push((p.entry.clone(), ms));
            if ms > p.spec.max_ms && self.stages[*k].stopped.is_none() {
                let message = format!(
                    "{}: kernel {} took {ms:.1} ms, more than max_ms = {} (frame {}); it was stopped, its last frame kept\n  fix: do less a frame, or raise max_ms in its [[actor.compute]] table",
                    p.spec.path.display(),
                    p.entry,
                    crate::params::num(p.spec.max_ms),
                    clock.frame
                );
                let f = StageFailure {
                    stage: *k,
                    why: Stopped::TooSlow {
                        ms,
                        max_ms: p.spec.max_ms,
                    },
                    message,
                };
                self.stages[*k].stopped = Some(f.clone());
                report.failures.push(f);
            }
        }
        if rolled_back {
            self.restore(q, positions, normals, &mut support)?;
        } else if self.owned.field.is_some() {
            self.last_range = last_range;
        }
        report.field_range = if self.owned.field.is_some() {
            self.last_range
        } else {
            None
        };
        self.publish(q, positions, normals, &mut support)?;
        core::finish(q)?;
        for e in &support {
            report.support_ms += event_ms(e)?;
        }
        Ok(report)
    }

    /// Waits for the frame; a frame still running after [`HANG_FACTOR`] × the kernels'
    /// `max_ms` (+ 1 s) is an error naming the kernel still running: OpenCL cannot stop a
    /// launched kernel, so the caller can only give up (the CLI exits).
    fn wait_or_hang(
        &self,
        q: &CommandQueue,
        launches: &[(usize, Event)],
        last: Option<&Event>,
        clock: Clock,
    ) -> Result<(), UserKernelError> {
        core::flush(q)?;
        let budget_ms: f64 = launches
            .iter()
            .map(|(k, _)| self.stages[*k].program.spec.max_ms)
            .sum::<f64>()
            * HANG_FACTOR
            + 1000.0;
        let start = std::time::Instant::now();
        let mut pause = std::time::Duration::from_micros(20);
        if let Some(last) = last {
            while !core::event_is_complete(last)? {
                if start.elapsed().as_secs_f64() * 1e3 > budget_ms {
                    let running = launches
                        .iter()
                        .find(|(_, e)| !core::event_is_complete(e).unwrap_or(true))
                        .map(|(k, _)| *k)
                        .unwrap_or(launches[0].0);
                    let p = &self.stages[running].program;
                    return Err(UserKernelError::Hung {
                        path: p.spec.path.display().to_string(),
                        entry: p.entry.clone(),
                        seconds: start.elapsed().as_secs_f64(),
                        frame: clock.frame,
                    });
                }
                std::thread::sleep(pause);
                pause = (pause * 2).min(std::time::Duration::from_millis(10));
            }
        }
        core::finish(q)?;
        Ok(())
    }

    /// Makes the buffers the running stages name, and the snapshots their writes need.
    fn ensure_buffers(&mut self, cl: &ClContext, running: &[usize]) -> Result<(), UserKernelError> {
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
            need.extend([
                Slot::NormalsPrev,
                Slot::Faces,
                Slot::VfOffsets,
                Slot::VfFaces,
            ]);
        }
        let ctx = &cl.context;
        let o = &mut self.owned;
        let t = &self.topology;
        let rw = core::MEM_READ_WRITE;
        let ro = core::MEM_READ_ONLY | core::MEM_COPY_HOST_PTR;
        let flat4 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let tris: Vec<u32> = self.triangles.iter().flatten().copied().collect();
        let make =
            |flags: MemFlags, len: usize, data: Option<&[f32]>| -> Result<Mem, core::Error> {
                // SAFETY: `data`, when given, holds `len` elements; len ≥ 1.
                unsafe { core::create_buffer(ctx, flags, len.max(1), data) }
            };
        let make_u = |d: &[u32]| -> Result<Mem, core::Error> {
            let one = [0u32];
            let d = if d.is_empty() { &one[..] } else { d };
            // SAFETY: copies `d`, at least one element.
            unsafe { core::create_buffer(ctx, ro, d.len(), Some(d)) }
        };
        if need.contains(&Slot::Field) && o.field.is_none() {
            let zeros = vec![0f32; n.max(1)];
            o.field = Some(make(rw | core::MEM_COPY_HOST_PTR, n, Some(&zeros))?);
        }
        if need.contains(&Slot::FieldPrev) && o.field_prev.is_none() {
            o.field_prev = Some(make(rw, n, None)?);
        }
        if need.contains(&Slot::PositionsPrev) && o.positions_prev.is_none() {
            o.positions_prev = Some(make(rw, 4 * n, None)?);
        }
        if need.contains(&Slot::NormalsPrev) && o.normals_prev.is_none() {
            o.normals_prev = Some(make(rw, 4 * n, None)?);
        }
        if need.contains(&Slot::RestPositions) && o.rest_positions.is_none() {
            o.rest_positions = Some(make(ro, 4 * n, Some(&flat4(&self.rest_positions)))?);
        }
        if need.contains(&Slot::RestNormals) && o.rest_normals.is_none() {
            o.rest_normals = Some(make(ro, 4 * n, Some(&flat4(&self.rest_normals)))?);
        }
        if need.contains(&Slot::RingOffsets) && o.ring_offsets.is_none() {
            o.ring_offsets = Some(make_u(&t.neighbour_offsets)?);
        }
        if need.contains(&Slot::RingNeighbours) && o.ring_neighbours.is_none() {
            o.ring_neighbours = Some(make_u(&t.neighbours)?);
        }
        if need.contains(&Slot::VfOffsets) && o.vf_offsets.is_none() {
            o.vf_offsets = Some(make_u(&t.face_offsets)?);
        }
        if need.contains(&Slot::VfFaces) && o.vf_faces.is_none() {
            o.vf_faces = Some(make_u(&t.faces)?);
        }
        if need.contains(&Slot::Faces) && o.faces.is_none() {
            o.faces = Some(make_u(&tris)?);
        }
        if normals_after && o.face_normals.is_none() {
            o.face_normals = Some(make(rw, 4 * self.triangles.len(), None)?);
        }
        if !self.seams.is_empty() && o.seam_source.is_none() {
            o.seam_source = Some(make_u(&self.seams)?);
        }
        let groups = n.div_ceil(SCAN_GROUP).max(1);
        while o.scan_range.len() < running.len() {
            o.scan_range.push(make(rw, 2 * groups, None)?);
            // SAFETY: no host data; `groups` u32s.
            o.scan_bad
                .push(unsafe { core::create_buffer::<_, u32>(ctx, rw, groups, None)? });
        }
        Ok(())
    }

    /// Sets stage `k`'s ABI arguments for this frame.
    fn bind_frame(
        &self,
        k: usize,
        positions: &Mem,
        normals: &Mem,
        clock: Clock,
    ) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let p = &self.stages[k].program;
        for (index, _, b) in &p.args {
            let Binding::Abi { slot, .. } = b else {
                continue;
            };
            let kernel = &p.kernel;
            let mem = |m: &Option<Mem>| -> Result<(), core::Error> {
                let m = m.as_ref().expect("ensure_buffers made every named buffer");
                core::set_kernel_arg(kernel, *index, ArgVal::mem(m))
            };
            match slot {
                Slot::Positions => core::set_kernel_arg(kernel, *index, ArgVal::mem(positions))?,
                Slot::Normals => core::set_kernel_arg(kernel, *index, ArgVal::mem(normals))?,
                Slot::Field => mem(&o.field)?,
                Slot::PositionsPrev => mem(&o.positions_prev)?,
                Slot::NormalsPrev => mem(&o.normals_prev)?,
                Slot::FieldPrev => mem(&o.field_prev)?,
                Slot::RestPositions => mem(&o.rest_positions)?,
                Slot::RestNormals => mem(&o.rest_normals)?,
                Slot::RingOffsets => mem(&o.ring_offsets)?,
                Slot::RingNeighbours => mem(&o.ring_neighbours)?,
                Slot::VfOffsets => mem(&o.vf_offsets)?,
                Slot::VfFaces => mem(&o.vf_faces)?,
                Slot::Faces => mem(&o.faces)?,
                Slot::VertexCount => {
                    core::set_kernel_arg(kernel, *index, ArgVal::scalar(&(self.welded as u32)))?
                }
                Slot::FaceCount => core::set_kernel_arg(
                    kernel,
                    *index,
                    ArgVal::scalar(&(self.triangles.len() as u32)),
                )?,
                Slot::Frame => core::set_kernel_arg(kernel, *index, ArgVal::scalar(&clock.frame))?,
                Slot::Time => core::set_kernel_arg(kernel, *index, ArgVal::scalar(&clock.time))?,
                Slot::Dt => core::set_kernel_arg(kernel, *index, ArgVal::scalar(&clock.dt))?,
            }
        }
        Ok(())
    }

    /// Copies the current state into the _prev buffers that exist.
    fn snapshot(
        &self,
        q: &CommandQueue,
        positions: &Mem,
        normals: &Mem,
        evs: &mut Vec<Event>,
    ) -> Result<(), UserKernelError> {
        let n = self.welded;
        let o = &self.owned;
        copy(q, positions, o.positions_prev.as_ref(), 4 * n, evs)?;
        copy(q, normals, o.normals_prev.as_ref(), 4 * n, evs)?;
        if let (Some(f), Some(fp)) = (&o.field, &o.field_prev) {
            copy(q, f, Some(fp), n, evs)?;
        }
        Ok(())
    }

    /// Puts the snapshot back (a kernel wrote NaN/Inf).
    fn restore(
        &self,
        q: &CommandQueue,
        positions: &Mem,
        normals: &Mem,
        evs: &mut Vec<Event>,
    ) -> Result<(), UserKernelError> {
        let n = self.welded;
        let o = &self.owned;
        if let Some(p) = &o.positions_prev {
            copy(q, p, Some(positions), 4 * n, evs)?;
        }
        if let Some(p) = &o.normals_prev {
            copy(q, p, Some(normals), 4 * n, evs)?;
        }
        if let (Some(f), Some(fp)) = (&o.field, &o.field_prev) {
            copy(q, fp, Some(f), n, evs)?;
        }
        Ok(())
    }

    /// Area-weighted vertex normals from the positions (kernels/normals.cl).
    fn normals(
        &self,
        q: &CommandQueue,
        positions: &Mem,
        normals: &Mem,
        evs: &mut Vec<Event>,
    ) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let (Some(tris), Some(fnrm), Some(vo), Some(vf)) =
            (&o.faces, &o.face_normals, &o.vf_offsets, &o.vf_faces)
        else {
            return Ok(());
        };
        let nf = self.triangles.len();
        let s = &self.support;
        core::set_kernel_arg(&s.face_normals, 0, ArgVal::mem(positions))?;
        core::set_kernel_arg(&s.face_normals, 1, ArgVal::mem(tris))?;
        core::set_kernel_arg(&s.face_normals, 2, ArgVal::mem(fnrm))?;
        core::set_kernel_arg(&s.face_normals, 3, ArgVal::scalar(&(nf as u32)))?;
        launch(q, &s.face_normals, nf, evs)?;
        let k = &s.vertex_normals;
        core::set_kernel_arg(k, 0, ArgVal::mem(fnrm))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(vo))?;
        core::set_kernel_arg(k, 2, ArgVal::mem(vf))?;
        core::set_kernel_arg(k, 3, ArgVal::mem(positions))?;
        core::set_kernel_arg(k, 4, ArgVal::mem(tris))?;
        core::set_kernel_arg(k, 5, ArgVal::mem(normals))?;
        core::set_kernel_arg(k, 6, ArgVal::scalar(&(self.welded as u32)))?;
        core::set_kernel_arg(k, 7, ArgVal::scalar(&0u32))?;
        core::set_kernel_arg(k, 8, ArgVal::scalar(&self.min_cross))?;
        launch(q, k, self.welded, evs)
    }

    /// Scan after a stage into its slot's buffers.
    fn scan(
        &self,
        q: &CommandQueue,
        slot: usize,
        positions: &Mem,
        normals: &Mem,
        evs: &mut Vec<Event>,
    ) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let k = &self.support.scan;
        let field = o.field.as_ref();
        core::set_kernel_arg(k, 0, ArgVal::mem(positions))?;
        core::set_kernel_arg(k, 1, ArgVal::mem(normals))?;
        // Without a field any buffer stands in; has_field = 0 keeps it unread.
        core::set_kernel_arg(k, 2, ArgVal::mem(field.unwrap_or(positions)))?;
        core::set_kernel_arg(k, 3, ArgVal::scalar(&(self.welded as u32)))?;
        core::set_kernel_arg(k, 4, ArgVal::scalar(&(field.is_some() as u32)))?;
        core::set_kernel_arg(k, 5, ArgVal::mem(&o.scan_range[slot]))?;
        core::set_kernel_arg(k, 6, ArgVal::mem(&o.scan_bad[slot]))?;
        let global = self.welded.div_ceil(SCAN_GROUP).max(1) * SCAN_GROUP;
        let mut ev = Event::null();
        // SAFETY: arguments set above; global is a multiple of the required group size.
        unsafe {
            core::enqueue_kernel(
                q,
                k,
                1,
                None,
                &[global, 1, 1],
                Some([SCAN_GROUP, 1, 1]),
                None::<&Event>,
                Some(&mut ev),
            )?;
        }
        evs.push(ev);
        Ok(())
    }

    /// The field into normals.w, then the seam copies.
    fn publish(
        &self,
        q: &CommandQueue,
        positions: &Mem,
        normals: &Mem,
        evs: &mut Vec<Event>,
    ) -> Result<(), UserKernelError> {
        let o = &self.owned;
        let s = &self.support;
        if let Some(f) = &o.field {
            core::set_kernel_arg(&s.pack, 0, ArgVal::mem(normals))?;
            core::set_kernel_arg(&s.pack, 1, ArgVal::mem(f))?;
            core::set_kernel_arg(&s.pack, 2, ArgVal::scalar(&(self.welded as u32)))?;
            launch(q, &s.pack, self.welded, evs)?;
        }
        if let Some(src) = &o.seam_source {
            let k = &s.gather_seams;
            core::set_kernel_arg(k, 0, ArgVal::mem(positions))?;
            core::set_kernel_arg(k, 1, ArgVal::mem(normals))?;
            core::set_kernel_arg(k, 2, ArgVal::mem(src))?;
            core::set_kernel_arg(k, 3, ArgVal::scalar(&(self.welded as u32)))?;
            core::set_kernel_arg(k, 4, ArgVal::scalar(&(self.seams.len() as u32)))?;
            launch(q, k, self.seams.len(), evs)?;
        }
        Ok(())
    }
}

fn build_support(cl: &ClContext) -> Result<Support, UserKernelError> {
    let mut src = String::new();
    for (name, text) in KERNEL_SOURCES {
        if name.ends_with("common.cl") || name.ends_with("normals.cl") || name.ends_with("seams.cl")
        {
            src.push_str(&format!("// ---- {name}\n{text}\n"));
        }
    }
    src.push_str("// ---- kernels/user_support.cl\n");
    src.push_str(SUPPORT);
    let device = cl.device.device_id;
    let program =
        core::create_program_with_source(&cl.context, &[CString::new(src).expect("no NUL")])?;
    let opts = CString::new("-cl-std=CL1.2").expect("static");
    if let Err(e) = core::build_program(&program, Some(&[device]), &opts, None, None) {
        let log = core::get_program_build_info(&program, device, core::ProgramBuildInfo::BuildLog)
            .map(|l| l.to_string())
            .unwrap_or_else(|_| e.to_string());
        return Err(UserKernelError::Build {
            path: "kernels/user_support.cl".into(),
            device: cl.device.label(),
            log,
        });
    }
    Ok(Support {
        face_normals: core::create_kernel(&program, "face_normals")?,
        vertex_normals: core::create_kernel(&program, "vertex_normals")?,
        gather_seams: core::create_kernel(&program, "gather_seams")?,
        scan: core::create_kernel(&program, "pbrcl_scan")?,
        pack: core::create_kernel(&program, "pbrcl_pack_field")?,
        _program: program,
    })
}

/// Enqueues `kernel` over `items` (no local size), keeping the event.
fn launch(
    q: &CommandQueue,
    kernel: &Kernel,
    items: usize,
    evs: &mut Vec<Event>,
) -> Result<(), UserKernelError> {
    if items == 0 {
        return Ok(());
    }
    let mut ev = Event::null();
    // SAFETY: the caller set every argument; the kernels check their bounds.
    unsafe {
        core::enqueue_kernel(
            q,
            kernel,
            1,
            None,
            &[items, 1, 1],
            None,
            None::<&Event>,
            Some(&mut ev),
        )?;
    }
    evs.push(ev);
    Ok(())
}

/// Copies `len` floats from `src` to `dst` (if there is a `dst`).
fn copy(
    q: &CommandQueue,
    src: &Mem,
    dst: Option<&Mem>,
    len: usize,
    evs: &mut Vec<Event>,
) -> Result<(), UserKernelError> {
    let Some(dst) = dst else { return Ok(()) };
    if len == 0 {
        return Ok(());
    }
    let mut ev = Event::null();
    core::enqueue_copy_buffer::<f32, _, _, _>(
        q,
        src,
        dst,
        0,
        0,
        len,
        None::<&Event>,
        Some(&mut ev),
    )?;
    evs.push(ev);
    Ok(())
}

fn event_ms(e: &Event) -> Result<f64, UserKernelError> {
    let t0 = core::get_event_profiling_info(e, ProfilingInfo::Start)?.time()?;
    let t1 = core::get_event_profiling_info(e, ProfilingInfo::End)?.time()?;
    Ok(t1.saturating_sub(t0) as f64 * 1e-6)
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
