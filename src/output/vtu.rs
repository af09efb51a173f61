//! VTK XML unstructured-grid frames (`.vtu`, one vertex cell per particle) and the `.pvd`
//! collection that ParaView opens as a time series. ASCII, so frames diff and inspect easily.

use crate::particles::{Particles, SurfaceFlag};
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

/// Writes one frame with point data: velocity, pressure, kind (0 fluid, 1 wall, 2 body), the
/// surface flag and, given `viscosity` (non-Newtonian fluids), the effective viscosity μ_i
/// (Pa·s; 0 on boundary particles, and on fluid in the frame before the first step). A Newtonian fluid's frames
/// have no viscosity array, so they are the same bytes as before the array existed.
pub fn write_frame(path: &Path, parts: &Particles, kinds: &[u8], viscosity: Option<&[f64]>) -> std::io::Result<()> {
    let n = parts.n();
    let mut s = String::with_capacity(n * 80);
    let _ = writeln!(s, "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">");
    s.push_str("<PointData Scalars=\"pressure\" Vectors=\"velocity\">\n<DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for v in &parts.vel {
        let _ = writeln!(s, "{:.6e} {:.6e} 0", v[0], v[1]);
    }
    s.push_str("</DataArray>\n<DataArray type=\"Float64\" Name=\"pressure\" format=\"ascii\">\n");
    for i in 0..n {
        let _ = writeln!(s, "{:.6e}", if i < parts.nf { parts.p[i] } else { 0.0 });
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"kind\" format=\"ascii\">\n");
    for k in kinds {
        let _ = writeln!(s, "{k}");
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"surface\" format=\"ascii\">\n");
    for i in 0..n {
        let f = if i < parts.nf { parts.flag[i] } else { SurfaceFlag::Interior };
        let _ = writeln!(s, "{}", f as u8);
    }
    if let Some(mu) = viscosity {
        s.push_str("</DataArray>\n<DataArray type=\"Float64\" Name=\"viscosity\" format=\"ascii\">\n");
        for i in 0..n {
            let m = if i < parts.nf { mu.get(i).copied().unwrap_or(0.0) } else { 0.0 };
            let _ = writeln!(s, "{m:.6e}");
        }
    }
    s.push_str("</DataArray>\n</PointData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for p in &parts.pos {
        let _ = writeln!(s, "{:.7e} {:.7e} 0", p[0], p[1]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for i in 0..n {
        let _ = writeln!(s, "{i}");
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 0..n {
        let _ = writeln!(s, "{}", i + 1);
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in 0..n {
        s.push_str("1\n");
    }
    s.push_str("</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    std::fs::write(path, s)
}

/// Rewrites the `.pvd` index listing every frame written so far (time, file name).
pub fn write_pvd(path: &Path, frames: &[(f64, String)]) -> std::io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    writeln!(f, "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>")?;
    for (t, name) in frames {
        writeln!(f, "<DataSet timestep=\"{t:.6}\" part=\"0\" file=\"{name}\"/>")?;
    }
    writeln!(f, "</Collection>\n</VTKFile>")
}
