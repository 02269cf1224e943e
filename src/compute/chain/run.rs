//! Enqueueing the chain: Laplacian sub-steps, normals, publish and reset, and clients'
//! kernels, each launch after the last with its event in the profile.

use ocl::core::{self, Event, Kernel};

use super::topology::NormalsTopology;
use super::{args, Chain};
use crate::compute::bind::NamedKernel;
use crate::compute::error::ComputeError;
use crate::compute::profile::Stage;
use crate::params::{Method, Weights};

impl Chain {
    /// Enqueues `kernel` over `items` work-items (rounded up to the work group) after the
    /// last command and profiles it as `stage`.
    fn launch(
        &mut self,
        stage: Stage,
        kernel: &NamedKernel,
        items: usize,
    ) -> Result<(), ComputeError> {
        self.launch_raw(stage, kernel.kernel(), items)
    }

    /// [`Chain::launch`] of a kernel the caller bound itself (a user kernel, by its ABI).
    fn launch_raw(
        &mut self,
        stage: Stage,
        kernel: &Kernel,
        items: usize,
    ) -> Result<(), ComputeError> {
        let wg = self.config.strategy.work_group.max(1);
        let global = [items.div_ceil(wg).max(1) * wg, 1, 1];
        let mut event = Event::null();
        // SAFETY: every kernel's arguments were set (by `args`, or by the client for an
        // external kernel) to live buffers of this context sized for `items`, and the
        // kernels check their index against the item count before touching memory.
        unsafe {
            core::enqueue_kernel(
                &self.cl.queue,
                kernel,
                1,
                None,
                &global,
                Some([wg, 1, 1]),
                self.profile.last_event(),
                Some(&mut event),
            )?;
        }
        self.profile.record(&self.cl.queue, stage, event)
    }

    /// Enqueues a client's `kernel` (its arguments set by the client, to buffers of this
    /// context) over `items` work-items after the chain's last command, profiled under
    /// `name` ([`Timings::external_ms`]); the chain's next command waits for it.
    pub fn enqueue_external(
        &mut self,
        name: &'static str,
        kernel: &Kernel,
        items: usize,
    ) -> Result<(), ComputeError> {
        self.launch_raw(Stage::External(name), kernel, items)
    }

    /// Enqueues one Laplacian sub-step with scale `s` (ping-pong).
    pub fn laplacian_step(&mut self, s: f64) -> Result<(), ComputeError> {
        let (src, dst) = (self.current, 1 - self.current);
        // Both or neither: a chain is made with smoothing's buffers or without.
        let (Some(_), Some(rows)) = (&self.pong, &self.topo.laplacian) else {
            return Err(ComputeError::NotAvailable {
                call: "laplacian_step",
                why: "this chain was made without smoothing's buffers (on_shared_for_client)",
            });
        };
        let which = match self.config.weights {
            Weights::Uniform => 0,
            Weights::Distance => 1,
        };
        let (k, smooth_weight) = match self.weighted_laplacian(which) {
            Some((k, w)) => (k, Some(w)),
            None => (self.kernels.laplacian[which].clone(), None),
        };
        args::Laplacian {
            input: self.buffer(src),
            output: self.buffer(dst),
            offsets: &rows.offsets,
            neighbours: &rows.entries,
            s,
            n: self.n as u32,
        }
        .set(&k, self.config.precision)?;
        if let Some(w) = smooth_weight {
            args::smooth_weight(&k, w)?;
        }
        self.launch(Stage::Laplacian, &k, self.n)?;
        self.current = dst;
        Ok(())
    }

    /// Enqueues `iterations` iterations of `method` (Taubin: λ then μ; Gaussian: λ).
    pub fn iterate(&mut self, method: Method, iterations: usize) -> Result<(), ComputeError> {
        let steps = method.sub_steps();
        for _ in 0..iterations {
            for &s in &steps {
                self.laplacian_step(s)?;
            }
        }
        Ok(())
    }

    /// Enqueues the vertex normals of the current positions in the layout's pass (csr: face
    /// normals then the gather; ring: the fused pass and its irregular list).
    pub fn recompute_normals(&mut self) -> Result<(), ComputeError> {
        if !self.config.strategy.normals {
            return Err(ComputeError::NotAvailable {
                call: "recompute_normals",
                why: "this chain was made without a normals pass (Strategy::normals)",
            });
        }
        self.profile.begin_normals();
        let p = self.config.precision;
        let weighting = self.config.normal_weighting.code();
        let (n, nf) = (self.n as u32, self.nf as u32);
        let pos = self.current_positions().clone();
        let mut launches: Vec<(Stage, NamedKernel, usize)> = Vec::new();
        let out = args::NormalsOut {
            normals: &self.normals,
            weighting,
            min_cross: self.min_cross,
        };
        match (&self.topo.normals, &self.kernels.ring) {
            (NormalsTopology::Ring { rows, list }, Some((ring, list_kernel))) => {
                let k = ring.clone();
                args::RowNormals {
                    positions: &pos,
                    offsets: &rows.offsets,
                    rows: &rows.entries,
                    n,
                    out,
                }
                .set(&k, p)?;
                launches.push((Stage::VertexNormals, k, self.n));
                if let Some(l) = list {
                    let k = list_kernel.clone();
                    args::ListNormals {
                        positions: &pos,
                        list: &l.list,
                        list_offsets: &l.offsets,
                        fan: &l.fan,
                        count: l.count as u32,
                        out,
                    }
                    .set(&k, p)?;
                    launches.push((Stage::VertexNormals, k, l.count));
                }
            }
            (NormalsTopology::TwoPass(t), None) => {
                let k = self.kernels.face_normals.clone();
                args::FaceNormals {
                    positions: &pos,
                    triangles: &t.triangles,
                    face_normals: &t.face_normals,
                    nf,
                }
                .set(&k)?;
                if nf > 0 {
                    launches.push((Stage::FaceNormals, k, self.nf));
                }
                let k = self.kernels.vertex_normals.clone();
                args::VertexNormals {
                    face_normals: &t.face_normals,
                    face_offsets: &t.face_offsets,
                    faces: &t.faces,
                    positions: &pos,
                    triangles: &t.triangles,
                    n,
                    out,
                }
                .set(&k, p)?;
                launches.push((Stage::VertexNormals, k, self.n));
            }
            _ => {
                return Err(ComputeError::NotAvailable {
                    call: "recompute_normals",
                    why: "the layout's normals buffers were not uploaded",
                })
            }
        }
        for (stage, k, items) in launches {
            self.launch(stage, &k, items)?;
        }
        Ok(())
    }

    /// Leaves the latest positions in `positions[0]` (on a shared chain, the GL buffer) — a
    /// device copy after an odd number of sub-steps — and, on shared buffers, copies each
    /// UV-seam vertex's position and normal from its welded position. Call after
    /// `recompute_normals`.
    pub fn publish(&mut self) -> Result<(), ComputeError> {
        if self.current == 1 {
            let mut event = Event::null();
            core::enqueue_copy_buffer::<f32, _, _, _>(
                &self.cl.queue,
                self.buffer(1).mem(),
                self.positions.mem(),
                0,
                0,
                self.config.precision.real4_bytes() / 4 * self.n,
                self.profile.last_event(),
                Some(&mut event),
            )?;
            self.profile
                .record(&self.cl.queue, Stage::CopyBack, event)?;
            self.current = 0;
        }
        let Some(shared) = &self.shared else {
            return Ok(());
        };
        let seams = shared.seams(self.n);
        if seams == 0 {
            return Ok(());
        }
        let k = self.kernels.gather_seams.clone();
        args::Seams {
            positions: &self.positions,
            normals: &self.normals,
            sources: &shared.seam_sources,
            welded: self.n as u32,
            seams: seams as u32,
        }
        .set(&k)?;
        self.launch(Stage::Seams, &k, seams)
    }

    /// Restores the original positions, recomputes normals from them and publishes: the
    /// state a fresh chain has after one `recompute_normals`. Shared chains only (a plain
    /// one is simply made again); inside acquire/release.
    pub fn reset(&mut self) -> Result<(), ComputeError> {
        let Some(shared) = &self.shared else {
            return Err(ComputeError::NotAvailable {
                call: "reset",
                why: "reset is for chains on shared buffers",
            });
        };
        shared.restore(
            &self.cl.queue,
            &self.positions,
            &self.normals,
            self.n,
            self.profile.last_event(),
        )?;
        self.profile.clear_last();
        self.current = 0;
        self.recompute_normals()?;
        self.publish()
    }

    /// Waits for the queue and moves the finished launches' durations into the timings.
    pub fn finish(&mut self) -> Result<(), ComputeError> {
        self.profile.finish(&self.cl.queue)
    }
}
