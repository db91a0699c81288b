//! A landscape as VTK XML files that ParaView opens (for users of Li et al.'s `h52vtp`
//! workflow): `landscape.vts`, the loss surface as a structured grid (α, β, loss) with the loss
//! as point data, and `path.vtp`, the optimisation path as a polyline at the plane's loss, with
//! each snapshot's index, episode, true loss, plane loss and off-plane residual. ASCII, floats
//! in Rust's shortest round-trip form, so a reader gets back the exact values.

use crate::{Error, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Writes `landscape.vts` and `path.vtp` into `out` (each atomically).
pub fn write(l: &landscape::Landscape, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::output(format!("{}: {e}", out.display())))?;
    let put = |name: &str, text: String| {
        run::write_atomic(&out.join(name), text.as_bytes()).map_err(Error::output)
    };
    put("landscape.vts", surface(l))?;
    put("path.vtp", path(l))
}

/// A number in VTK's ASCII (`nan`, `inf` and `-inf` as its C reader parses them).
fn num(v: f64) -> String {
    match v {
        v if v.is_nan() => "nan".into(),
        v if v.is_infinite() => (if v > 0.0 { "inf" } else { "-inf" }).into(),
        v => format!("{v:?}"),
    }
}

fn array(
    name: &str,
    kind: &str,
    components: usize,
    values: impl Iterator<Item = String>,
) -> String {
    let body: Vec<String> = values.collect();
    format!(
        "<DataArray type=\"{kind}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"ascii\">\n{}\n</DataArray>\n",
        body.join(" ")
    )
}

/// The grid: point (i, j) at (α_i, β_j, loss), i fastest (VTK's order); a non-finite loss
/// stands at height 0 and keeps its value in the `loss` array.
fn surface(l: &landscape::Landscape) -> String {
    let j = &l.json;
    let (na, nb) = (j.alpha.len(), j.beta.len());
    let at = |i: usize, k: usize| l.loss[i * nb + k];
    let order = || (0..nb).flat_map(move |k| (0..na).map(move |i| (i, k)));
    let points = order().map(|(i, k)| {
        let z = if at(i, k).is_finite() { at(i, k) } else { 0.0 };
        format!("{} {} {}", num(j.alpha[i]), num(j.beta[k]), num(z))
    });
    let loss = order().map(|(i, k)| num(at(i, k)));
    let extent = format!("0 {} 0 {} 0 0", na - 1, nb - 1);
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    let _ = write!(
        s,
        "<VTKFile type=\"StructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n\
         <StructuredGrid WholeExtent=\"{extent}\">\n<Piece Extent=\"{extent}\">\n\
         <PointData Scalars=\"loss\">\n{}</PointData>\n<Points>\n{}</Points>\n\
         </Piece>\n</StructuredGrid>\n</VTKFile>\n",
        array("loss", "Float64", 1, loss),
        array("points", "Float64", 3, points)
    );
    s
}

/// The path: one polyline through every snapshot at (α, β, the plane's loss there).
fn path(l: &landscape::Landscape) -> String {
    let j = &l.json;
    let n = j.trajectory.len();
    let z = |k: usize| {
        let v = j
            .plane_loss_at_trajectory
            .get(k)
            .copied()
            .unwrap_or(f64::NAN);
        if v.is_finite() {
            v
        } else {
            0.0
        }
    };
    let points = (0..n).map(|k| {
        let p = j.trajectory[k];
        format!("{} {} {}", num(p[0]), num(p[1]), num(z(k)))
    });
    let f = |v: &[f64]| v.iter().map(|&x| num(x)).collect::<Vec<_>>().into_iter();
    let mut data = String::new();
    data.push_str(&array(
        "snapshot",
        "Int64",
        1,
        (0..n).map(|k| k.to_string()),
    ));
    data.push_str(&array(
        "episode",
        "Int64",
        1,
        j.snapshot_episodes.iter().map(|e| e.to_string()),
    ));
    data.push_str(&array("true_loss", "Float64", 1, f(&j.trajectory_loss)));
    data.push_str(&array(
        "plane_loss",
        "Float64",
        1,
        f(&j.plane_loss_at_trajectory),
    ));
    data.push_str(&array(
        "off_plane_residual",
        "Float64",
        1,
        f(&j.trajectory_residual),
    ));
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    let _ = write!(
        s,
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n\
         <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"0\" NumberOfLines=\"{lines}\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n<PointData>\n{data}</PointData>\n\
         <Points>\n{}</Points>\n<Lines>\n{}{}</Lines>\n</Piece>\n</PolyData>\n</VTKFile>\n",
        array("points", "Float64", 3, points),
        array("connectivity", "Int64", 1, (0..n).map(|k| k.to_string())),
        array(
            "offsets",
            "Int64",
            1,
            (n > 0).then(|| n.to_string()).into_iter()
        ),
        lines = usize::from(n > 0),
    );
    s
}
