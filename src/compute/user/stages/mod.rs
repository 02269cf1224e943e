//! [`UserStages`]: the user kernels of one mesh run in order as stages of its device chain
//! (snapshot, launches, scans, rollback, field pack, publish), and what a frame reports.

use std::path::Path;

use ocl::core::{self, Mem, MemFlags};

use super::abi::Slot;
use super::weight_check::WeightCheck;
use super::{
    hang_budget_ms, same_file, Binding, UserKernelError, UserKernelSpec, UserProgram, SCAN_GROUP,
};
use crate::compute::bind::{self, Arg};
use crate::compute::buffers;
use crate::compute::{Chain, ClContext};
use crate::mesh::Topology;

mod first_frame;
mod report;
mod support;

pub use report::{Clock, FrameReport, StageFailure, Stopped};
pub(super) use support::enqueue_copy;
use support::{build_support, Support, PACK, RESTORE, SCAN, SNAPSHOT};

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

/// One stage: the program that runs and whether it was stopped.
struct Stage {
    program: UserProgram,
    /// The entry's name for the chain's profile (interned: `Stage::External` is `'static`).
    profile_name: &'static str,
    stopped: Option<StageFailure>,
    /// Whether its first frame ran (in a trial process on a CPU device, [`super::trial`]).
    trialed: bool,
    /// The program a reload replaced, kept until the new one's trial passed.
    previous: Option<UserProgram>,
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
    /// The `smooth_weight` snapshot and check, once a kernel writes the weights.
    weights: Option<WeightCheck>,
}

/// The kernels of [`UserStages`] and the host's helpers, built on a context before the
/// chain exists ([`UserStages::prebuild`]).
pub struct Prebuilt {
    programs: Vec<UserProgram>,
    support: Support,
}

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
    /// In the trial process: each kernel announced, its guards checked after it.
    child: bool,
    /// The field the first frame starts from (the trial process: the parent's).
    seed_field: Option<Vec<f32>>,
    /// A trial process started during the set-up, for the first frame.
    pending_trial: Option<super::trial::Pending>,
    /// Whether the field goes into normals.w each frame (where the renderer reads it).
    pack_field: bool,
    /// How long the last frame's wait took ([`UserStages::wait_or_hang`] sleeps most of it).
    last_wait: std::cell::Cell<std::time::Duration>,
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
        Self::with_texts(chain, mesh, specs, &[])
    }

    /// As [`UserStages::new`], with `texts[k]` (where given) as the text of `specs[k]`'s
    /// file instead of reading it: the trial process builds what its parent read.
    pub fn with_texts(
        chain: &Chain,
        mesh: &StageMesh,
        specs: &[UserKernelSpec],
        texts: &[String],
    ) -> Result<UserStages, UserKernelError> {
        let built = Self::prebuild(chain.cl(), specs, texts)?;
        Self::with_prebuilt(chain, mesh, built)
    }

    /// Builds every kernel of `specs` (with `texts[k]` where given) and the host's helpers
    /// on `cl`, before there is a chain: a start-up thread does it while the mesh is read
    /// (`pbrcl compute`, [`crate::compute::warmup`]). The first failure is returned.
    pub fn prebuild(
        cl: &ClContext,
        specs: &[UserKernelSpec],
        texts: &[String],
    ) -> Result<Prebuilt, UserKernelError> {
        let mut programs = Vec::with_capacity(specs.len());
        for (k, spec) in specs.iter().enumerate() {
            programs.push(match texts.get(k) {
                Some(t) => UserProgram::build_text(cl, spec, t.as_str().into())?,
                None => UserProgram::build(cl, spec)?,
            });
        }
        Ok(Prebuilt {
            programs,
            support: build_support(cl)?,
        })
    }

    /// The stages of `built` (made by [`UserStages::prebuild`] on `chain`'s context) on
    /// `chain`. `chain` must keep its vertices in `mesh`'s order (csr layout, or a shared
    /// chain).
    pub fn with_prebuilt(
        chain: &Chain,
        mesh: &StageMesh,
        built: Prebuilt,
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
        let stages = built
            .programs
            .into_iter()
            .map(|program| Stage {
                profile_name: intern(&program.entry),
                program,
                stopped: None,
                trialed: false,
                previous: None,
            })
            .collect();
        Ok(UserStages {
            stages,
            owned: Owned::default(),
            support: built.support,
            rest_positions: mesh.positions.to_vec(),
            rest_normals: mesh.normals.to_vec(),
            topology: mesh.topology.clone(),
            triangles: mesh.triangles.to_vec(),
            welded,
            last_range: None,
            child: false,
            seed_field: None,
            pending_trial: None,
            pack_field: true,
            last_wait: std::cell::Cell::default(),
        })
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
        let old = std::mem::replace(&mut self.stages[k].program, program);
        let st = &mut self.stages[k];
        // The program that last ran keeps its place until the new one's trial passes.
        if st.trialed {
            st.previous = Some(old);
        }
        st.profile_name = intern(&st.program.entry);
        st.stopped = None;
        st.trialed = false;
        Ok(())
    }

    /// No renderer reads these stages' normals.w (a run with no GL, [`super::plain`]): the
    /// field stays in its own buffer, and the per-frame pack into normals.w is left out.
    pub fn without_packing(&mut self) {
        self.pack_field = false;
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

    /// The field (welded order), when some kernel names it; waits for the queue.
    pub fn read_field(&self, chain: &Chain) -> Result<Option<Vec<f32>>, UserKernelError> {
        let Some(f) = &self.owned.field else {
            return Ok(None);
        };
        chain.cl().finish()?;
        Ok(Some(crate::compute::buffers::read(
            &chain.cl().queue,
            f,
            self.welded,
        )?))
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
        .sum::<u64>()
            + o.weights.as_ref().map_or(0, WeightCheck::device_bytes)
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
            // The chain may have moved and recomputed normals before (smoothing), which
            // clears normals.w: the field goes back in, the seams follow.
            self.publish(chain)?;
            chain.finish()?;
            chain_stages(chain.timings(), &mut report);
            report.support_ms = total_ms(chain.timings()) - report.laplacian_ms;
            report.field_range = self.owned.field.as_ref().and(self.last_range);
            return Ok(report);
        }
        self.ensure_buffers(chain, &running)?;
        let trial = self.trial_first_frame(chain, &running, clock)?;
        if let first_frame::Trial::Reverted(f) = trial {
            report.failures.push(f);
            self.publish(chain)?;
            chain.finish()?;
            return Ok(report);
        }
        let n = self.welded;
        self.snapshot(chain)?;
        for (slot, &k) in running.iter().enumerate() {
            self.bind_frame(k, chain, clock)?;
            if self.child {
                super::trial::before_stage(slot);
            }
            let st = &self.stages[k];
            // A driver's refusal (CL_OUT_OF_RESOURCES, …) names the kernel.
            chain
                .enqueue_external(st.profile_name, &st.program.kernel, n)
                .map_err(|e| UserKernelError::Entry {
                    path: crate::params::printable(&st.program.spec.path.display().to_string()),
                    problem: format!("kernel {}: the device refused its launch: {e}", st.program.entry),
                    fix: "use less private or local memory, fewer arguments, or a smaller loop; the device's limits are in `pbrcl info`".into(),
                })?;
            if self.child {
                self.check_guards(chain, k)?;
            }
            if st.program.spec.normals_after {
                chain.recompute_normals()?;
            }
            let p = &self.stages[k].program;
            let geometry =
                p.writes(Slot::Positions) || p.writes(Slot::Normals) || p.spec.normals_after;
            self.scan(chain, slot, geometry)?;
            if st_writes_weights(&self.stages[k].program) {
                if let Some(w) = &self.owned.weights {
                    w.scan(chain, &self.owned.scan_bad[slot])?;
                }
            }
        }
        self.wait_or_hang(chain, &running, clock)?;
        chain_stages(chain.timings(), &mut report);
        // The user launches' times, in launch order (the helpers have their own names).
        let user_ms: Vec<f64> = chain
            .timings()
            .external_ms
            .iter()
            .filter(|(name, _)| {
                ![SNAPSHOT, SCAN, RESTORE, PACK].contains(name)
                    && !WeightCheck::NAMES.contains(name)
            })
            .map(|(_, ms)| *ms)
            .collect();
        // The first stage whose scan found a bad value: roll the frame back, stop it.
        let groups = n.div_ceil(SCAN_GROUP).max(1);
        let q = &chain.cl().queue;
        let mut rolled_back = false;
        let mut last_range = None;
        for (slot, &k) in running.iter().enumerate() {
            // Blocking reads of exactly `groups` u32 / float2 elements, after the queue finished.
            let bad: Vec<u32> = buffers::read(q, &self.owned.scan_bad[slot], groups)?;
            let range: Vec<f32> = buffers::read(q, &self.owned.scan_range[slot], 2 * groups)?;
            if let Some(&v) = bad.iter().filter(|&&b| b != u32::MAX).min() {
                let p = &self.stages[k].program;
                let message = format!(
                    "{}: kernel {} wrote NaN or Inf{} at vertex {v} (frame {}); the frame was undone and the kernel stopped\n  fix: guard the division or sqrt that produced it{}, then save the file to reload",
                    p.spec.path.display(),
                    p.entry,
                    if st_writes_weights(p) { " (or a smooth_weight outside [0, 1])" } else { "" },
                    clock.frame,
                    if st_writes_weights(p) { " (clamp smooth_weight to [0, 1])" } else { "" },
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
        let before = total_ms(chain.timings()) - user_ms.iter().sum::<f64>() - report.laplacian_ms;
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
        if let first_frame::Trial::Passed { state, new } = trial {
            self.compare_first_frame(chain, &state, &new, clock, &mut report)?;
        }
        Ok(report)
    }

    /// Waits for the frame; a frame still running after its budget ([`hang_budget_ms`]) is
    /// an error naming the kernel: OpenCL cannot stop a launched
    /// kernel, so the caller can only give up (the CLI exits). Then the chain's finish.
    fn wait_or_hang(
        &self,
        chain: &mut Chain,
        running: &[usize],
        clock: Clock,
    ) -> Result<(), UserKernelError> {
        chain.cl().flush()?;
        let budget_ms = hang_budget_ms(running.iter().map(|&k| &self.stages[k].program.spec));
        let start = std::time::Instant::now();
        let mut pause = std::time::Duration::from_micros(20);
        if let Some(last) = chain.last_event().cloned() {
            // Most frames take what the last one took: sleep through most of that first,
            // then poll finely, so the wait ends within ~20 µs of the frame, not up to 1 ms
            // (a millisecond a frame is 100 ms of `compute`'s 100 frames).
            let expected = self.last_wait.get().mul_f64(0.8);
            if !expected.is_zero() && expected.as_secs_f64() * 1e3 < budget_ms {
                std::thread::sleep(expected);
            }
            while !crate::compute::profile::is_complete(&last)? {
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
                        path: crate::params::printable(&p.spec.path.display().to_string()),
                        entry: names.join(" → "),
                        seconds: start.elapsed().as_secs_f64(),
                        frame: clock.frame,
                    });
                }
                std::thread::sleep(pause);
                // At most 1 ms past the frame's end (a 10 ms cap added up to ~5 ms a frame
                // to `compute`'s frames, issue 22); the budget is checked as often.
                pause = (pause * 2).min(std::time::Duration::from_millis(1));
            }
        }
        self.last_wait.set(start.elapsed());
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
                        Slot::SmoothWeight => Slot::SmoothWeight,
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
        if need.contains(&Slot::SmoothWeight) {
            let writes = running
                .iter()
                .any(|&k| st_writes_weights(&self.stages[k].program));
            if writes && self.owned.weights.is_none() {
                self.owned.weights = Some(WeightCheck::new(chain)?);
            } else {
                chain.enable_smooth_weight()?;
            }
        }
        let ctx = &chain.cl().context;
        let seed = self.seed_field.take();
        let o = &mut self.owned;
        let ro = MemFlags::new().read_only();
        let flat4 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let empty = |len: usize| -> Result<Mem, UserKernelError> {
            Ok(buffers::empty::<f32>(ctx, len)?.mem().clone())
        };
        if need.contains(&Slot::Field) && o.field.is_none() {
            let start = seed
                .filter(|f| f.len() == n)
                .unwrap_or_else(|| vec![0f32; n]);
            o.field = Some(crate::compute::buffers::upload(
                ctx,
                MemFlags::new().read_write(),
                &start,
            )?);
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
        // The rest state, read-only, once a kernel names it.
        for (slot, buffer, host) in [
            (
                Slot::RestPositions,
                &mut o.rest_positions,
                &self.rest_positions,
            ),
            (Slot::RestNormals, &mut o.rest_normals, &self.rest_normals),
        ] {
            if need.contains(&slot) && buffer.is_none() {
                *buffer = Some(buffers::upload(ctx, ro, &flat4(host))?);
            }
        }
        let groups = n.div_ceil(SCAN_GROUP).max(1);
        while o.scan_range.len() < running.len() {
            o.scan_range.push(empty(2 * groups)?);
            o.scan_bad
                .push(buffers::empty::<u32>(ctx, groups)?.mem().clone());
        }
        Ok(())
    }

    /// The buffer bound to `slot` and what it is called in a message; `None`: a value.
    fn slot_mem<'a>(
        &'a self,
        slot: Slot,
        chain: &'a Chain,
    ) -> Option<(Option<&'a Mem>, &'static str)> {
        let o = &self.owned;
        let t = chain.topology();
        let csr = t.csr();
        Some(match slot {
            Slot::Positions => (Some(chain.current_positions().mem()), "positions"),
            Slot::Normals => (Some(chain.normals_buffer().mem()), "normals"),
            Slot::Field => (o.field.as_ref(), "field"),
            Slot::PositionsPrev => (o.positions_prev.as_ref(), "positions_prev"),
            Slot::NormalsPrev => (o.normals_prev.as_ref(), "normals_prev"),
            Slot::FieldPrev => (o.field_prev.as_ref(), "field_prev"),
            Slot::RestPositions => (o.rest_positions.as_ref(), "rest_positions"),
            Slot::RestNormals => (o.rest_normals.as_ref(), "rest_normals"),
            Slot::RingOffsets => (csr.map(|c| c.0.mem()), "1-ring CSR"),
            Slot::RingNeighbours => (csr.map(|c| c.1.mem()), "1-ring CSR"),
            Slot::VfOffsets => (t.face_offsets().map(|b| b.mem()), "vertex→face CSR"),
            Slot::VfFaces => (t.faces().map(|b| b.mem()), "vertex→face CSR"),
            Slot::Faces => (t.triangles().map(|b| b.mem()), "faces"),
            Slot::SmoothWeight => (
                chain.smooth_weight_buffer().map(|b| b.mem()),
                "smooth_weight",
            ),
            Slot::VertexCount | Slot::FaceCount | Slot::Frame | Slot::Time | Slot::Dt => {
                return None
            }
        })
    }

    /// Sets stage `k`'s ABI arguments for this frame.
    fn bind_frame(&self, k: usize, chain: &Chain, clock: Clock) -> Result<(), UserKernelError> {
        let p = &self.stages[k].program;
        let (vertices, faces) = (self.welded as u32, self.triangles.len() as u32);
        for (index, _, b) in &p.args {
            let Binding::Abi { slot, .. } = b else {
                continue;
            };
            let value = match slot {
                Slot::VertexCount => Arg::Uint(vertices),
                Slot::FaceCount => Arg::Uint(faces),
                Slot::Frame => Arg::Uint(clock.frame),
                Slot::Time => Arg::Float(clock.time),
                Slot::Dt => Arg::Float(clock.dt),
                _ => {
                    let Some((m, what)) = self.slot_mem(*slot, chain) else {
                        continue;
                    };
                    let m = m.ok_or_else(|| {
                        UserKernelError::Cl(core::Error::from(format!(
                            "the chain has no {what} (upload_topology)"
                        )))
                    })?;
                    bind::set_at(&p.kernel, *index, Arg::Mem(m))?;
                    continue;
                }
            };
            bind::set_at(&p.kernel, *index, value)?;
        }
        Ok(())
    }
}

/// Whether `p` writes `smooth_weight` (ABI 2): its weights are checked after it.
fn st_writes_weights(p: &UserProgram) -> bool {
    p.writes(Slot::SmoothWeight)
}

/// The chain's own stages (Laplacian sub-steps, normals passes) of finished `t` into `r`.
fn chain_stages(t: &crate::compute::Timings, r: &mut FrameReport) {
    let sum = |v: &[f64]| v.iter().fold(0.0, |a, x| a + x);
    r.laplacian_ms = sum(&t.laplacian_ms);
    r.sub_steps = t.laplacian_ms.len();
    r.normals_ms = sum(&t.face_normals_ms) + sum(&t.vertex_normals_ms);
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
