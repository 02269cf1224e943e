//! A private X server for the window tests: `Xvfb -displayfd 1` picks a free display number and
//! prints it once it accepts connections, so there is no race with other servers or tests.
//! Xvfb missing fails the test with the package to install — never a skip.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// A private Xvfb server, killed (this child only) on drop.
pub struct Xvfb {
    child: Child,
    /// `:N`, for `DISPLAY`.
    pub display: String,
}

impl Xvfb {
    /// A 1280×720 screen.
    pub fn start() -> Xvfb {
        Xvfb::with_screen("1280x720x24")
    }

    /// A screen of `geometry` (`WxHxDEPTH`).
    pub fn with_screen(geometry: &str) -> Xvfb {
        let bin = find_in_path("Xvfb").unwrap_or_else(|| {
            panic!(
                "Xvfb is not installed: the viewer tests need the Debian package `xvfb` \
                 (apt-get install xvfb; `make test` installs it)"
            )
        });
        let mut child = Command::new(bin)
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                geometry,
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb is installed but did not start");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = BufReader::new(stdout).read_line(&mut line);
            let _ = tx.send(line);
        });
        let line = match rx.recv_timeout(Duration::from_secs(30)) {
            Ok(l) if !l.trim().is_empty() => l,
            other => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("Xvfb gave no display number within 30 s ({other:?})");
            }
        };
        Xvfb {
            child,
            display: format!(":{}", line.trim()),
        }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn find_in_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}
