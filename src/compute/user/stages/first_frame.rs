//! The stages' side of the trial of a new or reloaded kernel's first frame ([`trial`]): the
//! state handed to the trial process, a reloaded kernel put back to its previous program
//! when its trial fails, the comparison of the trial's result with this process' own first
//! frame, and (in the trial process) the guard check after each kernel.

use ocl::core::Mem;

use super::{Binding, Clock, Stage, StageFailure, Stopped, UserStages};
use crate::compute::user::trial::{
    self,
    wire::{FrameHeader, FrameJob, Header, Setup, State},
};
use crate::compute::user::{abi, hang_budget_ms, UserKernelError};
use crate::compute::{buffers, guard, Chain};

/// What the trial said about this frame.
pub(super) enum Trial {
    /// No trial: every running kernel ran before, a GPU, or trials are off.
    None,
    /// It passed; `state` is its result, `new` the stages tried for the first time.
    Passed { state: State, new: Vec<usize> },
    /// It failed and every new kernel went back to its previous program (this frame is
    /// skipped): the failure, for the report.
    Reverted(StageFailure),
}

impl UserStages {
    /// Makes these stages the trial process' (the caller is [`trial::serve`]): each kernel
    /// announced and its guards checked, `field` the first frame's field, `rest_normals` the
    /// parent's (its chain computed them).
    pub fn trial_child(&mut self, field: Option<Vec<f32>>, rest_normals: Vec<[f32; 4]>) {
        self.child = true;
        self.seed_field = field;
        self.rest_normals = rest_normals;
        for s in &mut self.stages {
            s.trialed = true;
        }
    }

    /// Runs the frame about to start in a trial process when a running stage is new and
    /// the device is a CPU; see [`Trial`]. `Err`: a new kernel without a previous program
    /// failed its trial (the message names it).
    pub(super) fn trial_first_frame(
        &mut self,
        chain: &mut Chain,
        running: &[usize],
        clock: Clock,
    ) -> Result<Trial, UserKernelError> {
        let new: Vec<usize> = running
            .iter()
            .copied()
            .filter(|&k| !self.stages[k].trialed)
            .collect();
        if new.is_empty() {
            return Ok(Trial::None);
        }
        if chain.cl().device.is_gpu() || trial::program().is_none() {
            self.mark_trialed(&new);
            return Ok(Trial::None);
        }
        let specs: Vec<_> = running
            .iter()
            .map(|&k| self.stages[k].program.spec.clone())
            .collect();
        let texts: Vec<String> = running
            .iter()
            .map(|&k| self.stages[k].program.text.to_string())
            .collect();
        let frame = FrameJob {
            header: FrameHeader {
                entries: running
                    .iter()
                    .map(|&k| self.stages[k].program.entry.clone())
                    .collect(),
                clock,
            },
            rest_normals: self.rest_normals.clone(),
            state: self.read_state(chain)?,
        };
        let budget = hang_budget_ms(specs.iter());
        // A trial started on these kernels during the set-up ([`UserStages::adopt_trial`])
        // has built them already; another (a reload, a stopped stage) starts now.
        let pending = self
            .pending_trial
            .take()
            .filter(|p| p.is_for(&specs, &texts))
            .or_else(|| {
                trial::Pending::start_setup(&Setup {
                    header: Header {
                        device: chain.cl().device.label(),
                        specs,
                        texts,
                    },
                    rest_positions: self.rest_positions.clone(),
                    triangles: self.triangles.clone(),
                })
            });
        let verdict = match pending {
            None => Ok(None),
            Some(p) => p.finish(&frame, &self.rest_positions, budget),
        };
        match verdict {
            Ok(Some(state)) => {
                self.mark_trialed(&new);
                Ok(Trial::Passed { state, new })
            }
            Ok(None) => {
                self.mark_trialed(&new);
                Ok(Trial::None)
            }
            Err(e) if new.iter().all(|&k| self.stages[k].previous.is_some()) => {
                for &k in &new {
                    let st = &mut self.stages[k];
                    if let Some(p) = st.previous.take() {
                        st.program = p;
                        st.profile_name = super::intern(&st.program.entry);
                        st.trialed = true;
                    }
                }
                let message = format!("{e}\n(the previous program keeps running)");
                Ok(Trial::Reverted(StageFailure {
                    stage: new[0],
                    why: Stopped::Trial(message.clone()),
                    message,
                }))
            }
            Err(e) => Err(e),
        }
    }

    /// Takes a trial process started on these stages' kernels and mesh while the caller
    /// set up (see [`trial::Pending`]): the first frame's trial then waits only for the frame.
    pub fn adopt_trial(&mut self, pending: Option<trial::Pending>) {
        self.pending_trial = pending;
    }

    fn mark_trialed(&mut self, which: &[usize]) {
        for &k in which {
            let st: &mut Stage = &mut self.stages[k];
            st.trialed = true;
            st.previous = None;
        }
    }

    /// The buffers a frame reads and writes, as the device holds them now.
    fn read_state(&self, chain: &mut Chain) -> Result<State, UserKernelError> {
        chain.finish()?;
        let q = &chain.cl().queue;
        let n = self.welded;
        let read4 = |m: &Mem| -> Result<Vec<[f32; 4]>, UserKernelError> {
            Ok(bytemuck::cast_slice(&buffers::read::<f32>(q, m, 4 * n)?).to_vec())
        };
        let read1 = |m: Option<&Mem>| -> Result<Option<Vec<f32>>, UserKernelError> {
            Ok(match m {
                Some(m) => Some(buffers::read::<f32>(q, m, n)?),
                None => None,
            })
        };
        Ok(State {
            positions: read4(chain.current_positions())?,
            normals: read4(chain.normals_buffer())?,
            field: read1(self.owned.field.as_ref())?,
            weights: read1(chain.smooth_weight_buffer().map(|b| b.mem()))?,
        })
    }

    /// Compares this process' first frame of the `new` stages with the trial's `expected`;
    /// a difference stops the first of them, undoes the frame and is reported.
    pub(super) fn compare_first_frame(
        &mut self,
        chain: &mut Chain,
        expected: &State,
        new: &[usize],
        clock: Clock,
        report: &mut super::FrameReport,
    ) -> Result<(), UserKernelError> {
        let got = self.read_state(chain)?;
        let Some((what, vertex, there, here)) = first_difference(expected, &got) else {
            return Ok(());
        };
        let k = new[0];
        let p = &self.stages[k].program;
        let message = format!(
            "{}: kernel {}'s first frame (frame {}) differs between a trial process and this one ({what} of vertex {vertex}: {} there, {} here): it writes or reads memory outside its buffers, or its result depends on the order its work-items run in; it was stopped and the frame undone\n  fix: keep every index below vertex_count and write only element i = get_global_id(0) of positions, normals, field and smooth_weight",
            crate::params::printable(&p.spec.path.display().to_string()),
            p.entry,
            clock.frame,
            crate::params::num(there as f64),
            crate::params::num(here as f64),
        );
        let f = StageFailure {
            stage: k,
            why: Stopped::Trial(message.clone()),
            message,
        };
        self.stages[k].stopped = Some(f.clone());
        report.failures.push(f);
        self.restore(chain)?;
        self.publish(chain)?;
        chain.finish()?;
        Ok(())
    }

    /// In the trial process, after stage `k`'s launch: a write in a guard refuses it,
    /// naming the buffer and the element.
    pub(super) fn check_guards(&self, chain: &Chain, k: usize) -> Result<(), UserKernelError> {
        let Some(v) = guard::first_violation(&chain.cl().queue)? else {
            return Ok(());
        };
        let p = &self.stages[k].program;
        let name = p.args.iter().find_map(|(_, name, b)| match b {
            Binding::Abi { slot, .. } => self
                .slot_mem(*slot, chain)
                .and_then(|(m, _)| m)
                .filter(|m| m.as_ptr() as usize == v.buffer)
                .map(|_| name.clone()),
            Binding::Param(_) => None,
        });
        let elem = name.as_deref().and_then(abi::lookup).map_or(4, |a| {
            if a.type_name.contains('4') {
                16
            } else {
                4
            }
        }) as i64;
        let count = v.data_bytes as i64 / elem;
        let index = if v.offset >= 0 {
            format!(
                "[{}] (vertex_count + {})",
                count + v.offset / elem,
                v.offset / elem
            )
        } else {
            format!("[{}]", -((-v.offset + elem - 1) / elem))
        };
        Err(UserKernelError::Trial(format!(
            "{}: kernel {} writes outside its buffers on its first frame: {}{index}, which holds {count} elements (found in a trial process, so it is not run here)\n  fix: keep every index below vertex_count: return early when i = get_global_id(0) >= vertex_count, and write only element i",
            crate::params::printable(&p.spec.path.display().to_string()),
            p.entry,
            name.as_deref().unwrap_or("one of its buffers"),
        )))
    }
}

/// The first value that differs beyond float32 rounding: (what, vertex, expected, got).
fn first_difference(a: &State, b: &State) -> Option<(&'static str, usize, f32, f32)> {
    let close = |x: f32, y: f32| {
        x.to_bits() == y.to_bits()
            || (x.is_nan() && y.is_nan())
            || (x - y).abs() <= 1e-5 * (x.abs() + y.abs())
    };
    let four = |name, x: &[[f32; 4]], y: &[[f32; 4]]| {
        x.iter().zip(y).enumerate().find_map(|(v, (p, q))| {
            (0..4)
                .find(|&c| !close(p[c], q[c]))
                .map(|c| (name, v, p[c], q[c]))
        })
    };
    let one = |name, x: &Option<Vec<f32>>, y: &Option<Vec<f32>>| match (x, y) {
        (Some(x), Some(y)) => x
            .iter()
            .zip(y)
            .enumerate()
            .find(|(_, (p, q))| !close(**p, **q))
            .map(|(v, (p, q))| (name, v, *p, *q)),
        _ => None,
    };
    // normals.w is the host's copy of the field (packed for the renderer, or not), compared
    // as the field.
    let xyz = |v: &[[f32; 4]]| {
        v.iter()
            .map(|n| [n[0], n[1], n[2], 0.0])
            .collect::<Vec<_>>()
    };
    four("positions", &a.positions, &b.positions)
        .or_else(|| four("normals", &xyz(&a.normals), &xyz(&b.normals)))
        .or_else(|| one("field", &a.field, &b.field))
        .or_else(|| one("smooth_weight", &a.weights, &b.weights))
}
