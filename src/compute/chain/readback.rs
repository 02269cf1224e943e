//! Reading the chain's state back (in the file's order and frame) and writing positions in.

use ocl::core::Mem;

use super::{Chain, RawF32};
use crate::compute::buffers;
use crate::compute::error::ComputeError;
use crate::params::Precision;

impl Chain {
    /// Overwrites the current positions with `positions` (file frame and order), so one
    /// upload and one kernel build serve many runs (the stability grid).
    pub fn write_positions(&mut self, positions: &[[f64; 3]]) -> Result<(), ComputeError> {
        self.finish()?;
        if positions.len() != self.n {
            return Err(ComputeError::NotAvailable {
                call: "write_positions",
                why: "the positions are not of this chain's mesh",
            });
        }
        let data = self.perm.apply(positions);
        buffers::write_real4(
            &self.cl.queue,
            self.current_positions(),
            self.config.precision,
            &data,
            self.centre,
        )
    }

    /// Current positions in the file's vertex order and frame (the centre added back in
    /// float64).
    pub fn read_positions(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        self.finish()?;
        self.read_in_file_order(self.current_positions(), Some(self.centre))
    }

    /// Current unit vertex normals in the file's vertex order.
    pub fn read_normals(&mut self) -> Result<Vec<[f64; 3]>, ComputeError> {
        self.finish()?;
        self.read_in_file_order(&self.normals, None)
    }

    /// The `real4`s of `mem` in the file's vertex order as float64 triples (plus `centre`
    /// when given; normals get no `+ 0.0`, which would turn −0 into +0): one device read,
    /// then one pass that converts, un-permutes and re-centres together.
    fn read_in_file_order(
        &self,
        mem: &Mem,
        centre: Option<[f64; 3]>,
    ) -> Result<Vec<[f64; 3]>, ComputeError> {
        let (q, n) = (&self.cl.queue, self.n);
        Ok(match self.config.precision {
            Precision::F32 => {
                let w = buffers::read::<f32>(q, mem, 4 * n)?;
                let c: &[[f32; 4]] = bytemuck::cast_slice(&w);
                match centre {
                    Some([x, y, z]) => self
                        .perm
                        .undo_map(c, |p| [p[0] as f64 + x, p[1] as f64 + y, p[2] as f64 + z]),
                    None => self
                        .perm
                        .undo_map(c, |p| [p[0] as f64, p[1] as f64, p[2] as f64]),
                }
            }
            Precision::F64 => {
                let w = buffers::read::<f64>(q, mem, 4 * n)?;
                let c: &[[f64; 4]] = bytemuck::cast_slice(&w);
                match centre {
                    Some([x, y, z]) => self.perm.undo_map(c, |p| [p[0] + x, p[1] + y, p[2] + z]),
                    None => self.perm.undo_map(c, |p| [p[0], p[1], p[2]]),
                }
            }
        })
    }

    /// The raw float32 device words of positions and normals in the file's order (4 a
    /// vertex, relative to the centre), for bit-exact comparisons with what the GL buffers
    /// hold (float64 state is rounded to float32).
    pub fn read_raw_f32(&mut self) -> Result<RawF32, ComputeError> {
        self.finish()?;
        let read = |m: &Mem| -> Result<Vec<[f32; 4]>, ComputeError> {
            let q = &self.cl.queue;
            Ok(match self.config.precision {
                Precision::F32 => {
                    bytemuck::cast_slice(&buffers::read::<f32>(q, m, 4 * self.n)?).to_vec()
                }
                Precision::F64 => buffers::read_real4(q, m, Precision::F64, self.n)?
                    .into_iter()
                    .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32, 0.0])
                    .collect(),
            })
        };
        let p = self.perm.undo(&read(self.current_positions())?);
        let q = self.perm.undo(&read(&self.normals)?);
        Ok((
            bytemuck::cast_slice(&p).to_vec(),
            bytemuck::cast_slice(&q).to_vec(),
        ))
    }
}
