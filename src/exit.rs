//! Leaving the process at once, for a run whose OpenCL queue can never drain (a user kernel
//! given up on by the watchdog, [`crate::compute::user::is_hung`]): CPU OpenCL cannot abort
//! a running work-item, and any wait on that queue (a release, a finish, dropping the queue,
//! freeing the GL buffers the kernel writes) would hang or crash. So: the message as `main`
//! prints it, the pending temporaries removed, stdout flushed, then `_exit` without running
//! destructors or `atexit` handlers (the OpenCL runtime's would wait for its threads).

use std::io::Write as _;

/// Prints `error: {e:#}`, removes the pending temporary outputs, flushes, ends with code 1.
pub fn abandon(e: &anyhow::Error) -> ! {
    crate::output::remove_pending_temporaries();
    let _ = std::io::stdout().flush();
    eprintln!("{}", crate::params::terminal_safe(&format!("error: {e:#}")));
    let _ = std::io::stderr().flush();
    // SAFETY: `_exit` ends the process; nothing after it runs, and no Rust state is used.
    unsafe { libc::_exit(1) }
}
