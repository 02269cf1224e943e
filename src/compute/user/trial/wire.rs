//! What goes to a trial process on its stdin (the kernels, the mesh, the state before the
//! frame) and comes back on its stdout (the state after it): a JSON header, then raw
//! little-endian arrays, each length-prefixed (`u64::MAX`: absent).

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

/// The job's small part.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Header {
    /// [`crate::compute::DeviceInfoSummary::label`] of the parent's device.
    pub device: String,
    pub specs: Vec<UserKernelSpec>,
    /// The entry names the parent built, in order (for its messages).
    pub entries: Vec<String>,
    /// The text of each kernel as the parent read it: the trial reads no file (a FIFO
    /// gives its bytes once).
    #[serde(default)]
    pub texts: Vec<String>,
    pub clock: Clock,
}

/// A whole job.
#[derive(Clone, Debug)]
pub struct Job {
    pub header: Header,
    pub rest_positions: Vec<[f32; 4]>,
    pub rest_normals: Vec<[f32; 4]>,
    pub triangles: Vec<[u32; 3]>,
    pub state: State,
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
    pub fn write(&self, w: &mut impl Write) -> io::Result<()> {
        put(w, Some(&self.positions))?;
        put(w, Some(&self.normals))?;
        put(w, self.field.as_deref())?;
        put(w, self.weights.as_deref())
    }

    pub fn read(r: &mut impl Read) -> io::Result<State> {
        Ok(State {
            positions: need(get(r)?)?,
            normals: need(get(r)?)?,
            field: get(r)?,
            weights: get(r)?,
        })
    }
}

impl Job {
    pub fn write(&self, w: &mut impl Write) -> io::Result<()> {
        let header = serde_json::to_vec(&self.header)?;
        put(w, Some(&header))?;
        put(w, Some(&self.rest_positions))?;
        put(w, Some(&self.rest_normals))?;
        put(w, Some(&self.triangles))?;
        self.state.write(w)?;
        w.flush()
    }

    pub fn read(r: &mut impl Read) -> io::Result<Job> {
        let header: Vec<u8> = need(get(r)?)?;
        Ok(Job {
            header: serde_json::from_slice(&header)?,
            rest_positions: need(get(r)?)?,
            rest_normals: need(get(r)?)?,
            triangles: need(get(r)?)?,
            state: State::read(r)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_round_trips() {
        let job = Job {
            header: Header {
                device: "d".into(),
                specs: vec![UserKernelSpec::new("a.cl")],
                entries: vec!["a".into()],
                texts: vec!["__kernel void a() {}".into()],
                clock: Clock::fixed(3),
            },
            rest_positions: vec![[1.0, 2.0, 3.0, 1.0]],
            rest_normals: vec![[0.0, 0.0, 1.0, 0.0]],
            triangles: vec![[0, 0, 0]],
            state: State {
                positions: vec![[4.0; 4]],
                normals: vec![[5.0; 4]],
                field: None,
                weights: Some(vec![0.5]),
            },
        };
        let mut bytes = Vec::new();
        job.write(&mut bytes).unwrap();
        let back = Job::read(&mut bytes.as_slice()).unwrap();
        assert_eq!(back.state, job.state);
        assert_eq!(back.header.specs, job.header.specs);
        assert_eq!(back.header.texts, job.header.texts);
        assert_eq!(back.triangles, job.triangles);
    }
}
