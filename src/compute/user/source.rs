//! A user kernel's text: read once, capped, and what the compiler gets from it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::{UserKernelError, HEADER};

/// The text of each kernel path that is no regular file (a FIFO, `<(cat k.cl)`, a pipe
/// `/dev/fd/N`): such a stream gives its bytes once, so every later build (the viewer's
/// reload, a second set of stages) gets the text of the first read.
static STREAMS: Mutex<BTreeMap<PathBuf, Arc<str>>> = Mutex::new(BTreeMap::new());

/// `path`'s text, at most [`crate::input::KERNEL_CAP`] bytes; a stream's is read only once
/// per process (see [`STREAMS`]). A regular file is read again each time (a reload sees
/// the new text).
pub fn kernel_text(path: &Path) -> Result<Arc<str>, UserKernelError> {
    let stream = std::fs::metadata(path).is_ok_and(|m| !m.is_file());
    if stream {
        if let Some(t) = streams().get(path) {
            return Ok(t.clone());
        }
    }
    let text: Arc<str> = crate::input::read_text_bounded(path, "kernel", crate::input::KERNEL_CAP)
        .map_err(|e| match e {
            crate::input::InputError::Read { source, .. } => UserKernelError::Read {
                path: crate::params::printable(&path.display().to_string()),
                source,
            },
            too_long => UserKernelError::Input(too_long),
        })?
        .into();
    if stream {
        streams().insert(path.to_path_buf(), text.clone());
    }
    Ok(text)
}

fn streams() -> std::sync::MutexGuard<'static, BTreeMap<PathBuf, Arc<str>>> {
    STREAMS.lock().unwrap_or_else(|e| e.into_inner())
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
        .replace('"', "'")
        // A newline would end the directive and make the rest live source (issue 24).
        .replace(char::is_control, "?");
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
