//! What goes to a trial process on its stdin, in three messages (the kernels, as soon as the
//! device is known; the mesh, once the parent has it in its face order; then the frame: its
//! clock and the state before it) and comes back on its stdout (the state after it): each message a JSON header,
//! then raw little-endian arrays, each length-prefixed (`u64::MAX`: absent).

use std::io::{self, Read, Write};

use serde::{Deserialize, Serialize};

use crate::compute::user::{Clock, UserKernelSpec};

/// The buffers a frame reads and writes, welded order, as the device holds them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct State {
    pub positions: Vec<[f32; 4]>,
    pub normals: Vec<[f32; 4]>,
    pub field: Option<Vec<f32>>,
    pub weights: Option<Vec<f32>>,
}

/// The set-up's small part: what the trial builds before the frame's state exists.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    /// [`crate::compute::DeviceInfoSummary::label`] of the parent's device.
    pub device: String,
    pub specs: Vec<UserKernelSpec>,
    /// The text of each kernel as the parent read it: the trial reads no file (a FIFO
    /// gives its bytes once).
    #[serde(default)]
    pub texts: Vec<String>,
}

/// The frame's small part.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FrameHeader {
    /// The entry names the parent built, in order (for its messages).
    pub entries: Vec<String>,
    pub clock: Clock,
}

/// What the trial process can set up while its parent sets up too: the kernels and the
/// mesh (rest positions, triangles in the parent's face order).
#[derive(Clone, Debug)]
pub struct Setup {
    pub header: Header,
    pub rest_positions: Vec<[f32; 4]>,
    pub triangles: Vec<[u32; 3]>,
}

/// The frame itself: its clock, the rest normals the parent's chain computed, and the
/// state before it. Sent when the parent reaches the frame.
#[derive(Clone, Debug)]
pub struct FrameJob {
    pub header: FrameHeader,
    pub rest_normals: Vec<[f32; 4]>,
    pub state: State,
}

/// A whole job: the set-up, then the frame (two messages on the same stdin).
#[derive(Clone, Debug)]
pub struct Job {
    pub setup: Setup,
    pub frame: FrameJob,
}

fn put<T: bytemuck::Pod>(w: &mut impl Write, v: Option<&[T]>) -> io::Result<()> {
    match v {
        None => w.write_all(&u64::MAX.to_le_bytes()),
        Some(v) => {
            w.write_all(&(v.len() as u64).to_le_bytes())?;
            w.write_all(bytemuck::cast_slice(v))
        }
    }
}

/// At most this many elements an array (a trial of a capped mesh stays far below).
const MAX_LEN: u64 = 1 << 32;

fn get<T: bytemuck::Pod>(r: &mut impl Read) -> io::Result<Option<Vec<T>>> {
    let mut n = [0u8; 8];
    r.read_exact(&mut n)?;
    let n = u64::from_le_bytes(n);
    if n == u64::MAX {
        return Ok(None);
    }
    if n > MAX_LEN {
        return Err(io::Error::new(io::ErrorKind::InvalidData, "array too long"));
    }
    let mut v = vec![T::zeroed(); n as usize];
    r.read_exact(bytemuck::cast_slice_mut(&mut v))?;
    Ok(Some(v))
}

fn need<T>(v: Option<T>) -> io::Result<T> {
    v.ok_or_else(|| io::Error::new(io::ErrorKind::InvalidData, "a required array is absent"))
}

impl State {
    /// Writes the state; positions and normals equal to `base`'s (the rest state before a
    /// frame, the frame's state in its result: most kernels write neither) go as "as the
    /// base", so the two sides move a few MB, not tens.
    pub fn write(&self, w: &mut impl Write, base: Base) -> io::Result<()> {
        put(
            w,
            (self.positions != base.positions).then_some(&self.positions[..]),
        )?;
        put(
            w,
            (self.normals != base.normals).then_some(&self.normals[..]),
        )?;
        put(w, self.field.as_deref())?;
        put(w, self.weights.as_deref())
    }

    /// Reads a state [`State::write`] wrote; positions or normals sent "as the base" are
    /// left empty for [`State::fill`] (a mesh has vertices: empty is never a real array).
    pub fn read(r: &mut impl Read) -> io::Result<State> {
        Ok(State {
            positions: get(r)?.unwrap_or_default(),
            normals: get(r)?.unwrap_or_default(),
            field: get(r)?,
            weights: get(r)?,
        })
    }

    /// Positions and normals that came "as the base" from `base`.
    pub fn fill(&mut self, base: Base) {
        if self.positions.is_empty() {
            self.positions = base.positions.to_vec();
        }
        if self.normals.is_empty() {
            self.normals = base.normals.to_vec();
        }
    }
}

/// What a [`State`]'s positions and normals are sent against (see [`State::write`]).
#[derive(Clone, Copy)]
pub struct Base<'a> {
    pub positions: &'a [[f32; 4]],
    pub normals: &'a [[f32; 4]],
}

impl Header {
    pub fn write(&self, w: &mut impl Write) -> io::Result<()> {
        put(w, Some(&serde_json::to_vec(self)?))?;
        w.flush()
    }

    pub fn read(r: &mut impl Read) -> io::Result<Header> {
        let header: Vec<u8> = need(get(r)?)?;
        Ok(serde_json::from_slice(&header)?)
    }
}

impl Setup {
    pub fn write(&self, w: &mut impl Write) -> io::Result<()> {
        self.header.write(w)?;
        Setup::write_mesh(w, &self.rest_positions, &self.triangles)
    }

    /// The set-up's second part, sent once the parent has the mesh in its face order (the
    /// header may have gone long before: the trial builds its kernels meanwhile).
    pub fn write_mesh(
        w: &mut impl Write,
        rest_positions: &[[f32; 4]],
        triangles: &[[u32; 3]],
    ) -> io::Result<()> {
        put(w, Some(rest_positions))?;
        put(w, Some(triangles))?;
        w.flush()
    }

    /// The mesh part after `header` (read first, on its own).
    pub fn read_mesh(header: Header, r: &mut impl Read) -> io::Result<Setup> {
        Ok(Setup {
            header,
            rest_positions: need(get(r)?)?,
            triangles: need(get(r)?)?,
        })
    }

    pub fn read(r: &mut impl Read) -> io::Result<Setup> {
        let header = Header::read(r)?;
        Setup::read_mesh(header, r)
    }
}

impl FrameJob {
    /// Writes the frame; its state against the rest state (`rest_positions`: the set-up's).
    pub fn write(&self, w: &mut impl Write, rest_positions: &[[f32; 4]]) -> io::Result<()> {
        let header = serde_json::to_vec(&self.header)?;
        put(w, Some(&header))?;
        put(w, Some(&self.rest_normals))?;
        self.state.write(
            w,
            Base {
                positions: rest_positions,
                normals: &self.rest_normals,
            },
        )?;
        w.flush()
    }

    pub fn read(r: &mut impl Read, rest_positions: &[[f32; 4]]) -> io::Result<FrameJob> {
        let header: Vec<u8> = need(get(r)?)?;
        let rest_normals: Vec<[f32; 4]> = need(get(r)?)?;
        let mut state = State::read(r)?;
        state.fill(Base {
            positions: rest_positions,
            normals: &rest_normals,
        });
        Ok(FrameJob {
            header: serde_json::from_slice(&header)?,
            rest_normals,
            state,
        })
    }

    /// The base the trial's result is sent against: this frame's state.
    pub fn base(&self) -> Base<'_> {
        Base {
            positions: &self.state.positions,
            normals: &self.state.normals,
        }
    }
}

impl Job {
    pub fn write(&self, w: &mut impl Write) -> io::Result<()> {
        self.setup.write(w)?;
        self.frame.write(w, &self.setup.rest_positions)
    }

    pub fn read(r: &mut impl Read) -> io::Result<Job> {
        let setup = Setup::read(r)?;
        let frame = FrameJob::read(r, &setup.rest_positions)?;
        Ok(Job { setup, frame })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_round_trips() {
        let job = Job {
            setup: Setup {
                header: Header {
                    device: "d".into(),
                    specs: vec![UserKernelSpec::new("a.cl")],
                    texts: vec!["__kernel void a() {}".into()],
                },
                rest_positions: vec![[1.0, 2.0, 3.0, 1.0]],
                triangles: vec![[0, 0, 0]],
            },
            frame: FrameJob {
                header: FrameHeader {
                    entries: vec!["a".into()],
                    clock: Clock::fixed(3),
                },
                rest_normals: vec![[0.0, 0.0, 1.0, 0.0]],
                state: State {
                    positions: vec![[4.0; 4]],
                    normals: vec![[5.0; 4]],
                    field: None,
                    weights: Some(vec![0.5]),
                },
            },
        };
        let mut bytes = Vec::new();
        job.write(&mut bytes).unwrap();
        let back = Job::read(&mut bytes.as_slice()).unwrap();
        assert_eq!(back.frame.state, job.frame.state);
        assert_eq!(back.frame.rest_normals, job.frame.rest_normals);
        assert_eq!(back.frame.header.entries, job.frame.header.entries);
        assert_eq!(back.setup.header.specs, job.setup.header.specs);
        assert_eq!(back.setup.header.texts, job.setup.header.texts);
        assert_eq!(back.setup.triangles, job.setup.triangles);
        assert_eq!(back.setup.rest_positions, job.setup.rest_positions);
        // A state equal to the rest state goes "as the base" and comes back whole.
        let mut rest = job.clone();
        rest.frame.state.positions = rest.setup.rest_positions.clone();
        rest.frame.state.normals = rest.frame.rest_normals.clone();
        let mut short = Vec::new();
        rest.write(&mut short).unwrap();
        assert_eq!(short.len(), bytes.len() - 2 * 16);
        let back = Job::read(&mut short.as_slice()).unwrap();
        assert_eq!(back.frame.state, rest.frame.state);
    }
}
