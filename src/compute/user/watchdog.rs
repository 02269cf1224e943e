//! The watchdog's budget: how long a frame of user kernels may run before the run is given
//! up on. OpenCL cannot stop a launched kernel (and CPU OpenCL cannot abort a running
//! work-item), so a frame past its budget ends the process ([`crate::exit`]); nothing may
//! wait on its events after that, not even the "release even when it failed" path.

use super::{UserKernelError, UserKernelSpec, HANG_FACTOR, MAX_TIMEOUT_S};

/// The frame's budget in ms: the explicit timeouts of `specs` summed, plus, for those
/// without one, [`HANG_FACTOR`] × their `max_ms` summed + 1 s (today's default).
pub fn hang_budget_ms<'a>(specs: impl Iterator<Item = &'a UserKernelSpec>) -> f64 {
    let (mut explicit, mut default, mut any_default) = (0.0, 0.0, false);
    for s in specs {
        match s.timeout_s {
            Some(t) => explicit += t * 1e3,
            None => {
                default += s.max_ms * HANG_FACTOR;
                any_default = true;
            }
        }
    }
    explicit + if any_default { default + 1000.0 } else { 0.0 }
}

/// Whether `e` (anywhere in its chain) is a frame given up on ([`UserKernelError::Hung`]):
/// its queue cannot be drained, so the caller must not wait on it.
pub fn is_hung(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<UserKernelError>(),
            Some(UserKernelError::Hung { .. })
        )
    })
}

/// `--kernel-timeout SECONDS` / `timeout_s = SECONDS` checked: finite, > 0, at most
/// [`MAX_TIMEOUT_S`]. `Err` is the problem, for the caller's message.
pub fn timeout_s(seconds: f64) -> Result<f64, String> {
    if seconds.is_finite() && seconds > 0.0 && seconds <= MAX_TIMEOUT_S {
        Ok(seconds)
    } else {
        Err(format!(
            "{} is not a timeout: give seconds in (0, {MAX_TIMEOUT_S}], e.g. 5",
            crate::params::num(seconds)
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_budget_is_ten_max_ms_plus_a_second_and_explicit_ones_add() {
        let mut a = UserKernelSpec::new("a.cl");
        a.max_ms = 50.0;
        assert_eq!(hang_budget_ms([&a].into_iter()), 1500.0);
        let mut b = UserKernelSpec::new("b.cl");
        b.timeout_s = Some(2.0);
        assert_eq!(hang_budget_ms([&b].into_iter()), 2000.0);
        assert_eq!(hang_budget_ms([&a, &b].into_iter()), 3500.0);
        assert!(timeout_s(0.0).is_err() && timeout_s(f64::NAN).is_err());
        assert!(timeout_s(1e9).is_err());
        assert_eq!(timeout_s(0.5), Ok(0.5));
    }
}
