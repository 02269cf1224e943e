//! The (λ, μ) stability grid measured on a device (`pbrcl stability --grid`): every cell
//! smoothed by the chain, its top eigen-component and D-radius measured, next to what the
//! transfer function predicts (`crate::stability`).

use crate::compute::chain::MeshInput;
use crate::compute::{
    spectral, Chain, ChainConfig, ClContext, ComputeError, DeviceInfoSummary, Precision, Strategy,
};
use crate::mesh::{Mesh, Topology};
use crate::params::{Layout, NormalWeighting, Weights};
use crate::stability::{
    classify, d_centroid, d_radius, degrees, grid_method, lanczos_k_max, predicted_class,
    shape_frequency, transfer, Grid, GridCell, SpectralMeasure, LANCZOS_MAX_STEPS,
};

/// Lanczos steps of the grid's spectral measure.
pub const GRID_LANCZOS_STEPS: usize = 60;
/// Power-iteration steps of the grid's k_max and top eigenvector.
pub const GRID_POWER_ITERATIONS: usize = 3000;

/// Runs every (λ, μ) of the grid for `iterations` on `device` (float64 when it has
/// cl_khr_fp64, so that diverging cells stay finite), measuring the top eigen-component and
/// the D-radius, and predicts each from the transfer function.
pub fn run_grid(
    mesh: &Mesh,
    device: &DeviceInfoSummary,
    lambdas: &[f64],
    mus: &[f64],
    iterations: usize,
    tau: f64,
) -> Result<Grid, ComputeError> {
    let precision = if device.fp64 {
        Precision::F64
    } else {
        Precision::F32
    };
    let topology = Topology::build(mesh.positions.len(), &mesh.triangles);
    let ctx = ClContext::new(device)?;
    // k_max by the fast method (as every command's check); the power iteration only for the
    // top eigenvector, whose component the grid measures.
    let spectrum = spectral::k_max(&ctx, &topology, precision, GRID_POWER_ITERATIONS)?;
    let k_max = lanczos_k_max(&topology, LANCZOS_MAX_STEPS, |_| false).lower;
    let v = &spectrum.vector;
    let measure = SpectralMeasure::of_shape(&topology, &mesh.positions, GRID_LANCZOS_STEPS);
    let r0 = d_radius(&topology, &mesh.positions);
    let d = degrees(&topology);
    let centred = |p: &[[f64; 3]]| -> Vec<[f64; 3]> {
        let c = d_centroid(&d, p);
        p.iter()
            .map(|q| [q[0] - c[0], q[1] - c[1], q[2] - c[2]])
            .collect()
    };
    let signed = |p: &[[f64; 3]]| -> [f64; 3] {
        let mut s = [0.0; 3];
        for ((w, q), vi) in d.iter().zip(p).zip(v) {
            for k in 0..3 {
                s[k] += w * q[k] * vi;
            }
        }
        s
    };
    let c0 = signed(&centred(&mesh.positions));
    let a0 = (c0[0] * c0[0] + c0[1] * c0[1] + c0[2] * c0[2]).sqrt();
    let mut smoother = Chain::new(
        &ctx,
        MeshInput {
            positions: &mesh.positions,
            centre: mesh.centre(),
            triangles: &mesh.triangles,
            topology: &topology,
            pinned: None,
        },
        ChainConfig {
            precision,
            weights: Weights::Uniform,
            normal_weighting: NormalWeighting::Area,
            strategy: Strategy::of(Layout::Csr),
        },
    )?;
    let mut cells = Vec::with_capacity(lambdas.len() * mus.len());
    let mut bar = crate::progress::Bar::new(
        (lambdas.len() * mus.len()) as u64,
        &format!("stability grid on {}", mesh.source),
    );
    for &lambda in lambdas {
        for &mu in mus {
            bar.set(cells.len() as u64);
            let method = grid_method(lambda, mu);
            smoother.write_positions(&mesh.positions)?;
            smoother.iterate(method, iterations)?;
            let p_n = centred(&smoother.read_positions()?);
            smoother.iterate(method, 1)?;
            let p_n1 = centred(&smoother.read_positions()?);
            let (cn, cn1) = (signed(&p_n), signed(&p_n1));
            let an = (cn[0] * cn[0] + cn[1] * cn[1] + cn[2] * cn[2]).sqrt();
            // The signed ratio on the axis where the top component is largest.
            let axis = (0..3)
                .max_by(|&a, &b| cn[a].abs().total_cmp(&cn[b].abs()))
                .unwrap_or(0);
            let last = if cn[axis] != 0.0 {
                cn1[axis] / cn[axis]
            } else {
                0.0
            };
            let top_growth = if a0 > 0.0 { an / a0 } else { 0.0 };
            let rho = d_radius(&topology, &p_n) / r0;
            let grew = top_growth.is_nan() || top_growth > 1.0;
            let measured_diverging = (grew && last < 0.0) || !rho.is_finite();
            let (predicted, predicted_rho) =
                predicted_class(method, k_max, &measure, iterations, tau);
            cells.push(GridCell {
                lambda,
                mu,
                predicted,
                measured: classify(measured_diverging, rho, tau),
                f_at_k_max: transfer(method, k_max),
                measured_top_growth: top_growth,
                measured_top_last_ratio: last,
                predicted_radius_ratio: predicted_rho,
                measured_radius_ratio: rho,
            });
        }
    }
    bar.finish();
    Ok(Grid {
        mesh: mesh.source.clone(),
        vertices: mesh.positions.len(),
        k_max,
        shape_frequency: shape_frequency(&topology, &mesh.positions),
        iterations,
        tau,
        device: device.label(),
        lambdas: lambdas.to_vec(),
        mus: mus.to_vec(),
        cells,
    })
}
