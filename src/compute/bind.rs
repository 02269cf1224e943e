//! One binding mechanism for every kernel (issue 27): arguments are set by NAME, through the
//! kernel's own argument info (`clGetKernelArgInfo`; programs are built with
//! `-cl-kernel-arg-info`), the same path user kernels are checked against their ABI by.
//!
//! A built-in kernel is made with [`NamedKernel::with_args`]: the names the host binds are
//! checked against the names the `.cl` file declares when the program is built, so a
//! renamed, added or dropped parameter fails there with both lists, not as a wrong
//! positional index at launch. Programs created from binaries carry no argument info: a
//! cache of program binaries would have to keep each kernel's name table with it.

use std::sync::Arc;

use ocl::core::{
    self, ArgVal, Kernel, KernelArgAddressQualifier, KernelArgInfo, KernelArgInfoResult, Mem,
    Program,
};

use super::buffers::DeviceBuffer;
use super::error::ComputeError;
use crate::params::Precision;

/// One declared argument of a kernel, as its argument info reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct ArgDecl {
    pub name: String,
    /// The OpenCL type name (pointers with `*`), as the driver spells it.
    pub type_name: String,
    pub address: KernelArgAddressQualifier,
    /// `const`-qualified (a read-only pointer target).
    pub is_const: bool,
}

/// The arguments `kernel` declares, in order (its program built with `-cl-kernel-arg-info`).
pub fn arg_info(kernel: &Kernel) -> Result<Vec<ArgDecl>, core::Error> {
    let n = match core::get_kernel_info(kernel, core::KernelInfo::NumArgs)? {
        core::KernelInfoResult::NumArgs(n) => n,
        _ => 0,
    };
    (0..n)
        .map(|index| {
            let info = |what| core::get_kernel_arg_info(kernel, index, what, None);
            Ok(ArgDecl {
                name: match info(KernelArgInfo::Name)? {
                    KernelArgInfoResult::Name(s) => s.trim_end_matches('\0').to_string(),
                    _ => String::new(),
                },
                type_name: match info(KernelArgInfo::TypeName)? {
                    KernelArgInfoResult::TypeName(s) => s.trim_end_matches('\0').to_string(),
                    _ => String::new(),
                },
                address: match info(KernelArgInfo::AddressQualifier)? {
                    KernelArgInfoResult::AddressQualifier(a) => a,
                    _ => KernelArgAddressQualifier::Private,
                },
                is_const: match info(KernelArgInfo::TypeQualifier)? {
                    KernelArgInfoResult::TypeQualifier(q) => {
                        q.contains(core::KernelArgTypeQualifier::CONST)
                    }
                    _ => false,
                },
            })
        })
        .collect()
}

/// A value for one argument.
pub enum Arg<'a> {
    Mem(&'a Mem),
    Uint(u32),
    Int(i32),
    Float(f32),
    Float2([f32; 2]),
    Float4([f32; 4]),
    /// A `real`: float or double by the program's precision.
    Real(Precision, f64),
    /// `__local` scratch of this many bytes.
    Local(usize),
}

impl<'a, T> From<&'a DeviceBuffer<T>> for Arg<'a> {
    fn from(b: &'a DeviceBuffer<T>) -> Arg<'a> {
        Arg::Mem(b.mem())
    }
}

impl<'a> From<&'a Mem> for Arg<'a> {
    fn from(m: &'a Mem) -> Arg<'a> {
        Arg::Mem(m)
    }
}

impl From<u32> for Arg<'_> {
    fn from(v: u32) -> Self {
        Arg::Uint(v)
    }
}

/// A kernel with its argument names (index = position), read once when it is made.
#[derive(Clone, Debug)]
pub struct NamedKernel {
    kernel: Kernel,
    entry: Arc<str>,
    names: Arc<[String]>,
}

impl NamedKernel {
    /// Kernel `entry` of `program`, its names from its argument info.
    pub fn new(program: &Program, entry: &str) -> Result<NamedKernel, ComputeError> {
        let kernel = core::create_kernel(program, entry)?;
        let names: Vec<String> = arg_info(&kernel)?.into_iter().map(|a| a.name).collect();
        Ok(NamedKernel {
            kernel,
            entry: entry.into(),
            names: names.into(),
        })
    }

    /// As [`NamedKernel::new`], refused unless the kernel declares exactly `names` (in any
    /// order): every argument the host binds exists, and none is left unbound.
    pub fn with_args(
        program: &Program,
        entry: &str,
        names: &[&str],
    ) -> Result<NamedKernel, ComputeError> {
        let k = Self::new(program, entry)?;
        let missing: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| !k.names.iter().any(|d| d == n))
            .collect();
        let unbound: Vec<&str> = k
            .names
            .iter()
            .map(String::as_str)
            .filter(|d| !names.contains(d))
            .collect();
        if !missing.is_empty() || !unbound.is_empty() {
            return Err(ComputeError::Binding {
                kernel: k.entry.to_string(),
                problem: format!(
                    "the host binds {} it does not declare and declares {} the host does not bind",
                    list(&missing),
                    list(&unbound)
                ),
                declared: k.names.join(", "),
            });
        }
        Ok(k)
    }

    /// Sets argument `name`.
    pub fn set<'a>(&self, name: &str, arg: impl Into<Arg<'a>>) -> Result<(), ComputeError> {
        Ok(set_at(&self.kernel, self.index(name)?, arg.into())?)
    }

    /// The position of argument `name`.
    pub fn index(&self, name: &str) -> Result<u32, ComputeError> {
        self.names
            .iter()
            .position(|d| d == name)
            .map(|i| i as u32)
            .ok_or_else(|| ComputeError::Binding {
                kernel: self.entry.to_string(),
                problem: format!("it has no argument `{name}`"),
                declared: self.names.join(", "),
            })
    }

    /// The CL kernel, to enqueue.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }

    pub fn entry(&self) -> &str {
        &self.entry
    }
}

/// Sets argument `index` of `kernel`: the one `clSetKernelArg` of the crate, for a user
/// kernel whose indices its ABI check found by name (`compute::user`), and for
/// [`NamedKernel::set`].
pub fn set_at(kernel: &Kernel, index: u32, arg: Arg) -> Result<(), core::Error> {
    let k = kernel;
    match arg {
        Arg::Mem(m) => core::set_kernel_arg(k, index, ArgVal::mem(m)),
        Arg::Uint(v) => core::set_kernel_arg(k, index, ArgVal::scalar(&v)),
        Arg::Int(v) => core::set_kernel_arg(k, index, ArgVal::scalar(&v)),
        Arg::Float(v) => core::set_kernel_arg(k, index, ArgVal::scalar(&v)),
        Arg::Float2([x, y]) => {
            core::set_kernel_arg(k, index, ArgVal::vector(&ocl::prm::Float2::new(x, y)))
        }
        Arg::Float4([x, y, z, w]) => {
            core::set_kernel_arg(k, index, ArgVal::vector(&ocl::prm::Float4::new(x, y, z, w)))
        }
        Arg::Real(Precision::F32, v) => core::set_kernel_arg(k, index, ArgVal::scalar(&(v as f32))),
        Arg::Real(Precision::F64, v) => core::set_kernel_arg(k, index, ArgVal::scalar(&v)),
        Arg::Local(bytes) => core::set_kernel_arg(k, index, ArgVal::local::<u8>(&bytes)),
    }
}

fn list(names: &[&str]) -> String {
    if names.is_empty() {
        "nothing".into()
    } else {
        names.join(", ")
    }
}
