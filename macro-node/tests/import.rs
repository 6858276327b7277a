//! Imported flow fields: every VTK encoding and cell kind the importer claims, against
//! analytic fields; a revolved wedge against the 3-D field it was cut from; the shipped
//! OpenFOAM jet against the momentum of the jet; grains in the gas of a VOF field.

#![allow(clippy::unwrap_used, clippy::needless_range_loop)] // tests: a failed unwrap is a failed test; components compared by index

use std::io::Write;
use std::path::{Path, PathBuf};

use macro_node::flow::mesh::FieldNames;
use macro_node::flow::{FlowField, Placed, plate_load, vtk};
use macro_node::run::{Closure, Setup};
use macro_node::scene::Scene;

fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("import-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A mesh: points, cells (VTK type, point ids).
struct Mesh {
    points: Vec<[f64; 3]>,
    cells: Vec<(u8, Vec<usize>)>,
}

/// Hexahedra on a box, `n` cells per axis.
fn hex_box(n: [usize; 3], lo: [f64; 3], hi: [f64; 3]) -> Mesh {
    let id = |i: usize, j: usize, k: usize| (k * (n[1] + 1) + j) * (n[0] + 1) + i;
    let mut points = Vec::new();
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                let f = [i, j, k];
                points.push(std::array::from_fn(|d| {
                    lo[d] + (hi[d] - lo[d]) * f[d] as f64 / n[d] as f64
                }));
            }
        }
    }
    let mut cells = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                cells.push((
                    12,
                    vec![
                        id(i, j, k),
                        id(i + 1, j, k),
                        id(i + 1, j + 1, k),
                        id(i, j + 1, k),
                        id(i, j, k + 1),
                        id(i + 1, j, k + 1),
                        id(i + 1, j + 1, k + 1),
                        id(i, j + 1, k + 1),
                    ],
                ));
            }
        }
    }
    Mesh { points, cells }
}

/// The same box as tetrahedra, five per hexahedron (a split the importer does not use).
fn tet_box(n: [usize; 3], lo: [f64; 3], hi: [f64; 3]) -> Mesh {
    let h = hex_box(n, lo, hi);
    let mut cells = Vec::new();
    for (_, v) in &h.cells {
        for t in [
            [0, 1, 3, 4],
            [1, 2, 3, 6],
            [1, 4, 5, 6],
            [3, 4, 6, 7],
            [1, 3, 4, 6],
        ] {
            cells.push((10, t.iter().map(|&l| v[l]).collect()));
        }
    }
    Mesh {
        points: h.points,
        cells,
    }
}

/// A wedge of half-angle `half` (rad) about the file's +y axis, symmetric about the x–y
/// plane (OpenFOAM's layout): `nr` cells in radius up to `r_max`, `nz` along the axis up
/// to `h`; prisms (VTK wedges) on the axis, hexahedra elsewhere.
fn wedge(nr: usize, nz: usize, r_max: f64, h: f64, half: f64) -> Mesh {
    let mut points = vec![];
    // Axis points first (one per level), then two per (ring, level).
    for k in 0..=nz {
        points.push([0.0, h * k as f64 / nz as f64, 0.0]);
    }
    let ring = |i: usize, k: usize, side: usize| nz + 1 + ((i - 1) * (nz + 1) + k) * 2 + side;
    for i in 1..=nr {
        let r = r_max * i as f64 / nr as f64;
        for k in 0..=nz {
            let y = h * k as f64 / nz as f64;
            for s in [-1.0, 1.0] {
                points.push([r * half.cos(), y, s * r * half.sin()]);
            }
        }
    }
    let mut cells = Vec::new();
    for k in 0..nz {
        cells.push((
            13,
            vec![
                k,
                ring(1, k, 0),
                ring(1, k, 1),
                k + 1,
                ring(1, k + 1, 0),
                ring(1, k + 1, 1),
            ],
        ));
        for i in 1..nr {
            cells.push((
                12,
                vec![
                    ring(i, k, 0),
                    ring(i + 1, k, 0),
                    ring(i + 1, k, 1),
                    ring(i, k, 1),
                    ring(i, k + 1, 0),
                    ring(i + 1, k + 1, 0),
                    ring(i + 1, k + 1, 1),
                    ring(i, k + 1, 1),
                ],
            ));
        }
    }
    Mesh { points, cells }
}

#[derive(Clone, Copy, PartialEq)]
enum Enc {
    Ascii,
    Base64,
    AppendedRaw,
    Zlib,
    ZlibAppendedRaw,
}

fn b64(bytes: &[u8]) -> String {
    const T: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= c.len() {
                s.push(T[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Writes a `.vtu` by hand in one of VTK's encodings, UInt64 headers, Float64 data.
fn write_vtu(
    path: &Path,
    m: &Mesh,
    point: &[(&str, usize, Vec<f64>)],
    cell: &[(&str, usize, Vec<f64>)],
    enc: Enc,
) {
    let mut appended: Vec<u8> = Vec::new();
    let mut array = |ty: &str, name: &str, comps: usize, bytes: Vec<u8>, text: String| -> String {
        let head =
            format!("<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\"");
        match enc {
            Enc::Ascii => format!("{head} format=\"ascii\">{text}</DataArray>\n"),
            Enc::Base64 => {
                let mut b = (bytes.len() as u64).to_le_bytes().to_vec();
                b.extend(&bytes);
                format!("{head} format=\"binary\">{}</DataArray>\n", b64(&b))
            }
            Enc::Zlib => {
                let mut z =
                    flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                z.write_all(&bytes).unwrap();
                let c = z.finish().unwrap();
                let mut h = Vec::new();
                for v in [1u64, bytes.len() as u64, bytes.len() as u64, c.len() as u64] {
                    h.extend(v.to_le_bytes());
                }
                format!(
                    "{head} format=\"binary\">{}{}</DataArray>\n",
                    b64(&h),
                    b64(&c)
                )
            }
            Enc::ZlibAppendedRaw => {
                let mut z =
                    flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                z.write_all(&bytes).unwrap();
                let c = z.finish().unwrap();
                let off = appended.len();
                for v in [1u64, bytes.len() as u64, bytes.len() as u64, c.len() as u64] {
                    appended.extend(v.to_le_bytes());
                }
                appended.extend(&c);
                format!("{head} format=\"appended\" offset=\"{off}\"/>\n")
            }
            Enc::AppendedRaw => {
                let off = appended.len();
                appended.extend((bytes.len() as u64).to_le_bytes());
                appended.extend(&bytes);
                format!("{head} format=\"appended\" offset=\"{off}\"/>\n")
            }
        }
    };
    let f64s = |v: &[f64]| -> (Vec<u8>, String) {
        (
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            v.iter()
                .map(|x| format!("{x:e}"))
                .collect::<Vec<_>>()
                .join(" "),
        )
    };
    let i64s = |v: &[i64]| -> (Vec<u8>, String) {
        (
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(" "),
        )
    };
    let mut body = String::new();
    body.push_str("<PointData>\n");
    for (n, c, v) in point {
        let (b, t) = f64s(v);
        body.push_str(&array("Float64", n, *c, b, t));
    }
    body.push_str("</PointData>\n<CellData>\n");
    for (n, c, v) in cell {
        let (b, t) = f64s(v);
        body.push_str(&array("Float64", n, *c, b, t));
    }
    body.push_str("</CellData>\n<Points>\n");
    let flat: Vec<f64> = m.points.iter().flatten().copied().collect();
    let (b, t) = f64s(&flat);
    body.push_str(&array("Float64", "Points", 3, b, t));
    body.push_str("</Points>\n<Cells>\n");
    let conn: Vec<i64> = m
        .cells
        .iter()
        .flat_map(|c| c.1.iter().map(|&v| v as i64))
        .collect();
    let mut offs = Vec::new();
    let mut o = 0i64;
    for c in &m.cells {
        o += c.1.len() as i64;
        offs.push(o);
    }
    let (b, t) = i64s(&conn);
    body.push_str(&array("Int64", "connectivity", 1, b, t));
    let (b, t) = i64s(&offs);
    body.push_str(&array("Int64", "offsets", 1, b, t));
    let types: Vec<u8> = m.cells.iter().map(|c| c.0).collect();
    let tt = types
        .iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(" ");
    body.push_str(&array("UInt8", "types", 1, types, tt));
    body.push_str("</Cells>\n");
    let comp = if matches!(enc, Enc::Zlib | Enc::ZlibAppendedRaw) {
        " compressor=\"vtkZLibDataCompressor\""
    } else {
        ""
    };
    let mut out: Vec<u8> = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{comp}>\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n{body}</Piece>\n</UnstructuredGrid>\n",
        m.points.len(),
        m.cells.len()
    )
    .into_bytes();
    if matches!(enc, Enc::AppendedRaw | Enc::ZlibAppendedRaw) {
        out.extend(b"<AppendedData encoding=\"raw\">\n_");
        out.extend(&appended);
        out.extend(b"\n</AppendedData>\n");
    }
    out.extend(b"</VTKFile>\n");
    std::fs::write(path, out).unwrap();
}

/// Writes a legacy ASCII `.vtk` unstructured grid with point data.
fn write_legacy(path: &Path, m: &Mesh, point: &[(&str, usize, Vec<f64>)]) {
    let mut s = format!(
        "# vtk DataFile Version 3.0\nfield\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS {} double\n",
        m.points.len()
    );
    for p in &m.points {
        s.push_str(&format!("{:e} {:e} {:e}\n", p[0], p[1], p[2]));
    }
    let size: usize = m.cells.iter().map(|c| c.1.len() + 1).sum();
    s.push_str(&format!("CELLS {} {size}\n", m.cells.len()));
    for c in &m.cells {
        s.push_str(&format!(
            "{} {}\n",
            c.1.len(),
            c.1.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(" ")
        ));
    }
    s.push_str(&format!("CELL_TYPES {}\n", m.cells.len()));
    for c in &m.cells {
        s.push_str(&format!("{}\n", c.0));
    }
    s.push_str(&format!("POINT_DATA {}\n", m.points.len()));
    for (n, c, v) in point {
        if *c == 3 {
            s.push_str(&format!("VECTORS {n} double\n"));
        } else {
            s.push_str(&format!("SCALARS {n} double 1\nLOOKUP_TABLE default\n"));
        }
        for e in v.chunks(*c) {
            s.push_str(
                &e.iter()
                    .map(|x| format!("{x:e}"))
                    .collect::<Vec<_>>()
                    .join(" "),
            );
            s.push('\n');
        }
    }
    std::fs::write(path, s).unwrap();
}

const A: [[f64; 3]; 3] = [[30.0, -12.0, 5.0], [7.0, -20.0, 9.0], [-4.0, 11.0, -10.0]];
const B: [f64; 3] = [0.3, -1.0, 0.2];

fn linear(x: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|c| B[c] + A[c][0] * x[0] + A[c][1] * x[1] + A[c][2] * x[2])
}

fn names() -> FieldNames {
    FieldNames {
        velocity: "U".into(),
        volume_fraction: None,
        pressure: "p".into(),
    }
}

/// A deterministic sequence in [0, 1).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

#[test]
fn a_linear_field_is_exact_on_every_encoding_and_cell_kind() {
    // u = A x + b is linear: the tetrahedral interpolation reproduces it to round-off,
    // its gradient is A in every tetrahedron, so Du/Dt = A u (linear again) and ω are
    // exact too, whatever the cells (hexahedra, tetrahedra, prisms) and the encoding.
    let d = dir("linear");
    let (lo, hi) = ([-1e-3, 0.0, -2e-3], [2e-3, 1.5e-3, 1e-3]);
    let meshes = [
        ("hex", hex_box([5, 3, 4], lo, hi)),
        ("tet", tet_box([4, 3, 5], lo, hi)),
        ("wedge", wedge(6, 5, 2e-3, 1.5e-3, 0.2)),
    ];
    for (mname, m) in &meshes {
        let u: Vec<f64> = m.points.iter().flat_map(|&p| linear(p)).collect();
        let k: Vec<f64> = m.points.iter().map(|p| 0.01 + p[0]).collect();
        let e: Vec<f64> = vec![0.5; m.points.len()];
        let point = [("U", 3, u), ("k", 1, k), ("epsilon", 1, e)];
        let mut files = vec![];
        for (tag, enc) in [
            ("ascii", Enc::Ascii),
            ("base64", Enc::Base64),
            ("raw", Enc::AppendedRaw),
            ("zlib", Enc::Zlib),
            ("zlib-raw", Enc::ZlibAppendedRaw),
        ] {
            let f = d.join(format!("{mname}-{tag}.vtu"));
            write_vtu(&f, m, &point, &[], enc);
            files.push(f);
        }
        let f = d.join(format!("{mname}.vtk"));
        write_legacy(&f, m, &point);
        files.push(f);
        for f in &files {
            let imp = vtk::load(f, &names()).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let mut rng = 7u64;
            let (plo, phi) = if *mname == "wedge" {
                ([0.3e-3, 0.1e-3, -0.02e-3], [1.8e-3, 1.4e-3, 0.02e-3])
            } else {
                (lo, hi)
            };
            for _ in 0..200 {
                let x: [f64; 3] =
                    std::array::from_fn(|i| plo[i] + (phi[i] - plo[i]) * lcg(&mut rng));
                let s = imp.field.sample(x, 0.0);
                let want = linear(x);
                let acc: [f64; 3] =
                    std::array::from_fn(|c| (0..3).map(|j| A[c][j] * want[j]).sum());
                for c in 0..3 {
                    assert!(
                        (s.velocity[c] - want[c]).abs() < 1e-10,
                        "{}: {x:?} {:?} {want:?}",
                        f.display(),
                        s.velocity
                    );
                    assert!(
                        (s.acceleration[c] - acc[c]).abs() < 1e-8 * 100.0,
                        "{}: {:?} {acc:?}",
                        f.display(),
                        s.acceleration
                    );
                }
                let w = [A[2][1] - A[1][2], A[0][2] - A[2][0], A[1][0] - A[0][1]];
                for c in 0..3 {
                    assert!(
                        (s.vorticity[c] - w[c]).abs() < 1e-8,
                        "{}: {:?}",
                        f.display(),
                        s.vorticity
                    );
                }
                assert!((s.k - (0.01 + x[0])).abs() < 1e-12 && (s.epsilon - 0.5).abs() < 1e-12);
                assert!((s.liquid_fraction - 1.0).abs() < 1e-12);
            }
            // Outside the mesh: at rest.
            assert_eq!(imp.field.sample([1.0, 1.0, 1.0], 0.0).velocity, [0.0; 3]);
        }
    }
}

#[test]
fn parallel_pieces_and_multiblocks_are_merged() {
    // A box cut in two along z, as a .pvtu of two .vtu pieces and as a .vtm of the same
    // pieces plus a surface block (skipped): the linear field is exact across the cut.
    let d = dir("pieces");
    let halves = [
        hex_box([3, 3, 2], [0.0; 3], [1e-3, 1e-3, 0.5e-3]),
        hex_box([3, 3, 2], [0.0, 0.0, 0.5e-3], [1e-3, 1e-3, 1e-3]),
    ];
    for (i, m) in halves.iter().enumerate() {
        let u: Vec<f64> = m.points.iter().flat_map(|&p| linear(p)).collect();
        write_vtu(
            &d.join(format!("part{i}.vtu")),
            m,
            &[("U", 3, u)],
            &[],
            Enc::Base64,
        );
    }
    std::fs::write(
        d.join("all.pvtu"),
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PUnstructuredGrid GhostLevel=\"0\">\n<PPointData>\n<PDataArray type=\"Float64\" Name=\"U\" NumberOfComponents=\"3\"/>\n</PPointData>\n<PPoints>\n<PDataArray type=\"Float64\" NumberOfComponents=\"3\"/>\n</PPoints>\n<Piece Source=\"part0.vtu\"/>\n<Piece Source=\"part1.vtu\"/>\n</PUnstructuredGrid>\n</VTKFile>\n",
    )
    .unwrap();
    std::fs::write(
        d.join("all.vtm"),
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"vtkMultiBlockDataSet\" version=\"1.0\">\n<vtkMultiBlockDataSet>\n<DataSet index=\"0\" name=\"internal0\" file=\"part0.vtu\"/>\n<DataSet index=\"1\" name=\"internal1\" file=\"part1.vtu\"/>\n<DataSet index=\"2\" name=\"plate\" file=\"plate.vtp\"/>\n</vtkMultiBlockDataSet>\n</VTKFile>\n",
    )
    .unwrap();
    for f in ["all.pvtu", "all.vtm"] {
        let imp = vtk::load(&d.join(f), &names()).unwrap_or_else(|e| panic!("{f}: {e}"));
        let mut rng = 5u64;
        for _ in 0..100 {
            let x: [f64; 3] = std::array::from_fn(|_| 1e-3 * lcg(&mut rng));
            let (s, want) = (imp.field.sample(x, 0.0), linear(x));
            for c in 0..3 {
                assert!((s.velocity[c] - want[c]).abs() < 1e-10, "{f} {x:?}");
            }
        }
    }
}

#[test]
fn cell_data_is_reconstructed_at_the_points() {
    // A linear field given only at the cell centres of a uniform box: the volume-weighted
    // mean over the cells around an interior point is its value there (the centres lie
    // symmetrically about it), so the field is exact one cell in from the boundary.
    let d = dir("cells");
    let (lo, hi) = ([0.0; 3], [1e-3, 1e-3, 1e-3]);
    let m = hex_box([5, 5, 5], lo, hi);
    let u: Vec<f64> = m
        .cells
        .iter()
        .flat_map(|c| {
            let x: [f64; 3] =
                std::array::from_fn(|i| c.1.iter().map(|&v| m.points[v][i]).sum::<f64>() / 8.0);
            linear(x)
        })
        .collect();
    let f = d.join("cells.vtu");
    write_vtu(&f, &m, &[], &[("U", 3, u)], Enc::Base64);
    let imp = vtk::load(&f, &names()).unwrap();
    let mut rng = 3u64;
    for _ in 0..100 {
        let x: [f64; 3] = std::array::from_fn(|_| 0.2e-3 + 0.6e-3 * lcg(&mut rng));
        let (s, want) = (imp.field.sample(x, 0.0), linear(x));
        for c in 0..3 {
            assert!(
                (s.velocity[c] - want[c]).abs() < 1e-10,
                "{x:?}: {:?} {want:?}",
                s.velocity
            );
        }
    }
}

/// An axisymmetric field with swirl in cylindrical components about the file's +y:
/// u_r = a r (1 − z/H), u_θ = w r, u_z = −2 a z (1 − z/(2H)) — divergence-free.
fn swirl(x: [f64; 3], origin: [f64; 3]) -> [f64; 3] {
    let (a, w, h) = (2000.0, 3000.0, 2e-3);
    let p = [x[0] - origin[0], x[1] - origin[1], x[2] - origin[2]];
    let (z, r) = (p[1], p[0].hypot(p[2]));
    let ur = a * r * (1.0 - z / h);
    let uz = -2.0 * a * z * (1.0 - z / (2.0 * h));
    let (c, s) = if r > 0.0 {
        (p[0] / r, p[2] / r)
    } else {
        (1.0, 0.0)
    };
    // radial = (c, 0, s); azimuthal (axis × radial, axis +y) = (s, 0, −c).
    let ut = w * r;
    [ur * c + ut * s, uz, ur * s - ut * c]
}

#[test]
fn a_revolved_wedge_equals_the_3d_field_it_was_cut_from() {
    // The same axisymmetric field with swirl on a 3-D box (placed, not revolved) and on a
    // 5° wedge (revolved), both in a file frame whose axis is +y and whose plate centre is
    // off the file's origin: at scene points the two agree within their interpolation
    // error, and both match the field itself.
    let d = dir("wedge");
    let origin = [0.0, 0.0, 0.0];
    let (r_max, h) = (3e-3, 2e-3);
    let boxm = hex_box([40, 20, 40], [-r_max, 0.0, -r_max], [r_max, h, r_max]);
    let wedm = wedge(40, 20, r_max, h, 2.5f64.to_radians());
    let mut out = vec![];
    for (tag, m, revolve) in [("box", &boxm, false), ("wedge", &wedm, true)] {
        let u: Vec<f64> = m.points.iter().flat_map(|&p| swirl(p, origin)).collect();
        let f = d.join(format!("{tag}.vtu"));
        write_vtu(&f, m, &[("U", 3, u)], &[], Enc::Base64);
        let imp = vtk::load(&f, &names()).unwrap();
        out.push(Placed::new(imp.field, origin, [0.0, 1.0, 0.0], revolve, &imp.points).unwrap());
    }
    let mut rng = 11u64;
    let (mut worst_pair, mut worst_exact, mut worst_acc) = (0.0f64, 0.0f64, 0.0f64);
    let scale = 2000.0 * r_max * 2.0; // the largest speeds, m/s
    for _ in 0..300 {
        let (r, phi, z) = (
            0.9 * r_max * lcg(&mut rng).sqrt(),
            std::f64::consts::TAU * lcg(&mut rng),
            h * (0.05 + 0.9 * lcg(&mut rng)),
        );
        let x = [r * phi.cos(), r * phi.sin(), z];
        let (a, b) = (out[0].sample(x, 0.0), out[1].sample(x, 0.0));
        // The exact field in the scene frame: file point (x, z, −y) for radial = file x.
        let fx = [x[0], z, -x[1]];
        let e = swirl(fx, origin);
        let exact = [e[0], -e[2], e[1]];
        for c in 0..3 {
            worst_pair = worst_pair.max((a.velocity[c] - b.velocity[c]).abs() / scale);
            worst_exact = worst_exact.max((b.velocity[c] - exact[c]).abs() / scale);
            worst_acc = worst_acc.max((a.acceleration[c] - b.acceleration[c]).abs());
        }
    }
    // Linear interpolation of a quadratic field on cells of 0.15 mm and 0.1 mm: errors of
    // order (Δx)² |∇²u| / 8, a few 1e-3 of the speed scale.
    assert!(worst_pair < 5e-3, "box vs wedge: {worst_pair}");
    assert!(worst_exact < 5e-3, "wedge vs exact: {worst_exact}");
    // Du/Dt (up to ~ a² r ~ 1.2e4 m/s²) agrees within a few per cent.
    assert!(
        worst_acc < 0.05 * 2000.0f64.powi(2) * r_max * 4.0,
        "{worst_acc}"
    );
}

#[test]
fn unreadable_fields_say_what_is_wrong() {
    let d = dir("bad");
    let m = hex_box([1, 1, 1], [0.0; 3], [1.0; 3]);
    let u: Vec<f64> = vec![0.0; 24];
    let check = |f: &Path, needle: &str| {
        let e = match vtk::load(f, &names()) {
            Ok(_) => panic!("{}: accepted", f.display()),
            Err(e) => e.to_string(),
        };
        assert!(
            e.contains(needle) && e.contains(&f.display().to_string()),
            "{needle}: {e}"
        );
    };
    // No velocity array: the message lists what the file has.
    let f = d.join("novel.vtu");
    write_vtu(&f, &m, &[("p", 1, vec![0.0; 8])], &[], Enc::Ascii);
    check(&f, "no velocity array \"U\"");
    check(&f, "p (point, 1)");
    // Polyhedra, 2-D cells.
    for (ty, needle) in [(42u8, "-poly-decomp"), (9, "2-D")] {
        let mut m2 = hex_box([1, 1, 1], [0.0; 3], [1.0; 3]);
        m2.cells[0].0 = ty;
        if ty == 9 {
            m2.cells[0].1.truncate(4);
        }
        let f = d.join(format!("type{ty}.vtu"));
        write_vtu(&f, &m2, &[("U", 3, u.clone())], &[], Enc::Ascii);
        check(&f, needle);
    }
    // A truncated file, garbage, a missing file.
    let f = d.join("cut.vtu");
    write_vtu(&f, &m, &[("U", 3, u.clone())], &[], Enc::Base64);
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    check(&f, "not a readable VTK file");
    let f = d.join("junk.vtk");
    std::fs::write(&f, "solid\n").unwrap();
    check(&f, "not a readable VTK file");
    let e = vtk::load(&d.join("absent.vtu"), &names())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("absent.vtu") && e.contains("no such file"),
        "{e}"
    );
}

fn openfoam_scene() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/jet_openfoam/jet.toml");
    let mut s = Scene::load(&path).unwrap();
    let file = path.parent().unwrap().join(s.fluid.file.as_ref().unwrap());
    s.fluid.file = Some(file.display().to_string());
    s
}

#[test]
fn the_openfoam_jet_loads_the_plate_as_a_free_jet_does() {
    // interFoam's solution of the paper's jet (scenes/jet_openfoam), imported, revolved
    // and placed: the pressure on the plate integrates to ρQV and peaks at ½ρV² within
    // 3 % (a free jet turned through 90°; OpenFOAM's own patch integral gives 0.995).
    let s = openfoam_scene();
    let setup = Setup::new(s.clone(), Closure::Correlation, 1).unwrap();
    let load = plate_load(
        setup.flow.as_ref(),
        s.target.plate,
        200,
        setup.fluid.density,
        10.0,
        1.5e-3,
    )
    .unwrap();
    assert!(
        (load.plate_force_over_rho_q_v - 1.0).abs() < 0.03,
        "{load:?}"
    );
    assert!(
        (load.stagnation_over_half_rho_v2 - 1.0).abs() < 0.03,
        "{load:?}"
    );
    // The jet column, the film and the air are where they should be.
    let jet = setup.flow.sample([0.0, 0.0, 3e-3], 0.0);
    assert!(
        (jet.velocity[2] + 10.0).abs() < 0.3 && jet.liquid_fraction > 0.99,
        "{jet:?}"
    );
    let film = setup.flow.sample([0.0, 5e-3, 0.1e-3], 0.0);
    assert!(
        film.velocity[1] > 7.0 && film.liquid_fraction > 0.9,
        "{film:?}"
    );
    let air = setup.flow.sample([3e-3, 3e-3, 3e-3], 0.0);
    assert!(air.liquid_fraction < 0.1, "{air:?}");
    assert!(setup.gas.is_some());
}

#[test]
fn a_grain_in_the_gas_of_a_vof_field_falls_through_air() {
    // Still fluid, liquid below z = 1 mm and air above: a 200 µm sand grain released at
    // rest at 3 mm falls through the air nearly freely (air drag over 5 ms: < 5 %), reaches
    // the surface (z = 1.25 mm, where the interpolated fraction is one half) at ~0.19 m/s,
    // then slows in the water toward its terminal speed there (~2.5 cm/s).
    let d = dir("vof");
    let m = hex_box([4, 4, 10], [-2e-3, -2e-3, 0.0], [2e-3, 2e-3, 5e-3]);
    let u = vec![0.0; 3 * m.points.len()];
    let alpha: Vec<f64> = m
        .points
        .iter()
        .map(|p| if p[2] <= 1e-3 { 1.0 } else { 0.0 })
        .collect();
    let f = d.join("vof.vtu");
    write_vtu(
        &f,
        &m,
        &[("U", 3, u), ("alpha.water", 1, alpha)],
        &[],
        Enc::Base64,
    );
    let mut s = openfoam_scene();
    s.fluid.file = Some(f.display().to_string());
    s.fluid.axisymmetric = false;
    s.fluid.axis = None;
    s.sediment.forces = vec![
        "drag".into(),
        "buoyancy".into(),
        "gravity".into(),
        "added-mass".into(),
    ];
    s.sediment.eddies = false;
    s.numerics.max_time = 0.1;
    let setup = Setup::new(s, Closure::Correlation, 1).unwrap();
    let mut g = setup.launch(0, 0.0, false);
    g.g.diameter = 2e-4;
    g.g.x = [0.0, 0.0, 3e-3];
    g.g.u = [0.0; 3];
    let t_air = 0.005;
    while g.t < t_air {
        setup.advance(&mut g);
    }
    let free = 9.81 * g.t;
    assert!(g.g.x[2] > 1e-3, "still in the air");
    assert!(
        (-g.g.u[2] / free - 1.0).abs() < 0.05,
        "{} vs {free}",
        -g.g.u[2]
    );
    while g.fate.is_none() && g.g.x[2] > 0.3e-3 {
        setup.advance(&mut g);
    }
    assert!(
        g.fate.is_none() && -g.g.u[2] < 0.05,
        "slowed in the water: {:?} {:?}",
        g.g.u,
        g.fate
    );
}

#[test]
fn a_legacy_structured_grid_keeps_the_trilinear_lookup() {
    // STRUCTURED_POINTS of the linear field u = A x + b: the single rectilinear grid is
    // read into the trilinear lookup (exact for a linear field, up to vtkio's single
    // precision ORIGIN and SPACING: 6e-8 relative, ~1e-9 m/s here).
    let d = dir("sp");
    let (nx, ny, nz) = (6usize, 3usize, 5usize);
    let (o, h) = ([-1e-3, -1e-4, 0.0], [4e-4, 1e-4, 2e-4]);
    let mut vtk = format!(
        "# vtk DataFile Version 3.0\nfield\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS {nx} {ny} {nz}\nORIGIN {} {} {}\nSPACING {} {} {}\nPOINT_DATA {}\nVECTORS velocity double\n",
        o[0],
        o[1],
        o[2],
        h[0],
        h[1],
        h[2],
        nx * ny * nz
    );
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let x = [
                    o[0] + h[0] * i as f64,
                    o[1] + h[1] * j as f64,
                    o[2] + h[2] * k as f64,
                ];
                let u = linear(x);
                vtk.push_str(&format!("{:e} {:e} {:e}\n", u[0], u[1], u[2]));
            }
        }
    }
    let f = d.join("grid.vtk");
    std::fs::write(&f, vtk).unwrap();
    // Named "U" in the scene: refused, the file's vector is "velocity".
    assert!(vtk::load(&f, &names()).is_err());
    // Not named: the file's only vector.
    let default = FieldNames {
        velocity: String::new(),
        ..names()
    };
    let imp = vtk::load(&f, &default).unwrap();
    assert!(
        imp.description.contains("rectilinear"),
        "{}",
        imp.description
    );
    let mut rng = 9u64;
    for _ in 0..100 {
        let x: [f64; 3] = std::array::from_fn(|i| o[i] + h[i] * [5.0, 2.0, 4.0][i] * lcg(&mut rng));
        let (s, want) = (imp.field.sample(x, 0.0), linear(x));
        for c in 0..3 {
            assert!((s.velocity[c] - want[c]).abs() < 1e-7, "{x:?}");
        }
    }
}

/// A smooth axisymmetric stagnation flow about the scene's z, divergence-free:
/// u_r = a r e^{−z/L}, u_z = −2 a L (1 − e^{−z/L}) (far from the plate a uniform jet at
/// −2aL; at the plate a radial outflow), with its exact Du/Dt and vorticity.
struct Smooth {
    a: f64,
    l: f64,
}

impl Smooth {
    /// (u_r, u_z) at radius r and height z.
    fn cyl(&self, r: f64, z: f64) -> (f64, f64) {
        let e = (-z / self.l).exp();
        (self.a * r * e, -2.0 * self.a * self.l * (1.0 - e))
    }
}

impl FlowField for Smooth {
    fn sample(&self, x: [f64; 3], _t: f64) -> macro_node::flow::FlowSample {
        let (a, l) = (self.a, self.l);
        let r = x[0].hypot(x[1]);
        let z = x[2].max(0.0);
        let e = (-z / l).exp();
        let (c, s) = if r > 0.0 {
            (x[0] / r, x[1] / r)
        } else {
            (1.0, 0.0)
        };
        let (ur, uz) = self.cyl(r, z);
        let ar = a * a * r * e * (2.0 - e);
        let az = 4.0 * a * a * l * e * (1.0 - e);
        let wt = -a * r * e / l;
        macro_node::flow::FlowSample {
            velocity: [ur * c, ur * s, uz],
            acceleration: [ar * c, ar * s, az],
            vorticity: [-wt * s, wt * c, 0.0],
            ..Default::default()
        }
    }
}

#[test]
fn an_imported_wedge_of_a_smooth_jet_gives_the_analytic_ledger() {
    // The same smooth flow analytic and as a 5° wedge of 0.1 mm cells (file axis +y,
    // revolved): same sediments, same step and injection, so the ledgers differ only by
    // the interpolation error (velocity ~ (Δx)² |∇²u| / 8 ≈ 2e-3 of the speed scale, Du/Dt
    // by first-order differences). Impact count, mean speed and angle, and the erosion
    // summed from the ledger agree within 2 % (measured: 1038 against 1036 impacts, the
    // others within 0.3 %).
    let flow = Smooth {
        a: 3000.0,
        l: 1.5e-3,
    };
    let d = dir("smooth");
    let m = wedge(80, 60, 8e-3, 6e-3, 2.5f64.to_radians());
    let u: Vec<f64> = m
        .points
        .iter()
        .flat_map(|p| {
            let r = p[0].hypot(p[2]);
            let (ur, uz) = flow.cyl(r, p[1]);
            let (c, s) = if r > 0.0 {
                (p[0] / r, p[2] / r)
            } else {
                (1.0, 0.0)
            };
            [ur * c, uz, ur * s]
        })
        .collect();
    let f = d.join("smooth.vtu");
    write_vtu(&f, &m, &[("U", 3, u)], &[], Enc::Base64);
    let text = |fluid: &str| {
        format!(
            "[fluid]\n{fluid}\nspeed = 9.0\nradius = 1.5e-3\nstandoff = 5e-3\n\n[sediment]\nmaterial = \"silica\"\nforces = [\"drag\", \"pressure-gradient\", \"added-mass\", \"lift\", \"buoyancy\", \"gravity\"]\nmass_concentration = 0.01\ncount = 600\nsize = {{ distribution = \"weibull\", scale = 1.2e-4, shape = 2.0, min = 2e-5, max = 5e-4, basis = \"mass\" }}\n\n[target]\nmaterial = \"copper-c1020\"\nplate = 10e-3\nwall_spacing = 1e-4\n\n[closure]\nsource = \"correlation\"\n"
        )
    };
    let mut analytic = Setup::new(
        Scene::parse(&text("model = \"impinging-jet\""), "a.toml").unwrap(),
        Closure::Correlation,
        4,
    )
    .unwrap();
    analytic.flow = Box::new(Smooth {
        a: 3000.0,
        l: 1.5e-3,
    });
    let imported = Setup::new(
        Scene::parse(
            &text(&format!(
                "model = \"imported\"\nfile = \"{}\"\naxisymmetric = true\naxis = [0.0, 1.0, 0.0]",
                f.display()
            )),
            "i.toml",
        )
        .unwrap(),
        Closure::Correlation,
        4,
    )
    .unwrap();
    assert_eq!(analytic.dt, imported.dt);
    let stats = |s: &Setup| {
        let r = macro_node::run::run(s, 600, 1, 0, &|_| {});
        let n = r.ledger.len() as f64;
        let speed = r.ledger.iter().map(|e| e.speed).sum::<f64>() / n;
        let angle = r.ledger.iter().map(|e| e.angle).sum::<f64>() / n;
        let eroded: f64 = r.ledger.iter().map(|e| e.mass * e.erosion_rate).sum();
        (n, speed, angle, eroded)
    };
    let (a, b) = (stats(&analytic), stats(&imported));
    assert!(a.0 > 300.0, "{a:?}");
    for (x, y, what) in [
        (a.0, b.0, "impacts"),
        (a.1, b.1, "mean speed"),
        (a.2, b.2, "mean angle"),
        (a.3, b.3, "eroded mass"),
    ] {
        assert!(
            (y / x - 1.0).abs() < 0.02,
            "{what}: analytic {x}, imported {y}"
        );
    }
}

#[test]
fn k_omega_fields_drive_the_eddies_through_epsilon() {
    // A RANS k–ω field: ε = β* k ω with β* = C_µ = 0.09, and the summary's turbulence
    // says which; without k the field is laminar.
    let d = dir("omega");
    let m = hex_box([2, 2, 2], [0.0; 3], [1e-3; 3]);
    let n = m.points.len();
    let u = vec![0.0; 3 * n];
    let f = d.join("kw.vtu");
    write_vtu(
        &f,
        &m,
        &[
            ("U", 3, u.clone()),
            ("k", 1, vec![0.02; n]),
            ("omega", 1, vec![500.0; n]),
        ],
        &[],
        Enc::Ascii,
    );
    let imp = vtk::load(&f, &names()).unwrap();
    assert_eq!(imp.turbulence, macro_node::flow::mesh::Turbulence::KOmega);
    let s = imp.field.sample([5e-4; 3], 0.0);
    assert!(
        (s.k - 0.02).abs() < 1e-15 && (s.epsilon - 0.09 * 0.02 * 500.0).abs() < 1e-12,
        "{s:?}"
    );
    let f = d.join("laminar.vtu");
    write_vtu(&f, &m, &[("U", 3, u)], &[], Enc::Ascii);
    let imp = vtk::load(&f, &names()).unwrap();
    assert_eq!(imp.turbulence, macro_node::flow::mesh::Turbulence::Laminar);
    assert_eq!(imp.field.sample([5e-4; 3], 0.0).k, 0.0);
}

#[test]
fn fuzzer_findings_are_refused_not_panics() {
    // fuzz-crash-vtk-xml-182: a cut file whose VTKFile tag has a non-UTF-8 byte where an
    // attribute's quote should be (the attribute reader sliced inside the character).
    let d = dir("fuzzed");
    let f = d.join("cut.vtu");
    let mut b = b"<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=".to_vec();
    b.push(0xb3);
    b.extend_from_slice(b"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"5\" Number_fCells=\"2\">\n<PointData>\n<DataArray type=\"Float64\" Name=\"U\" NumberOfComponents=\"3\" format=\"ascii\">0 0 -1 0 0 -1 1");
    std::fs::write(&f, b).unwrap();
    assert!(vtk::load(&f, &names()).is_err());
    // The long run's findings inside vtkio (it panics): an empty ASCII data array, a
    // piece without Points — refused as malformed files.
    let m = hex_box([1, 1, 1], [0.0; 3], [1.0; 3]);
    let good = d.join("good.vtu");
    write_vtu(&good, &m, &[("U", 3, vec![0.0; 24])], &[], Enc::Ascii);
    let text = std::fs::read_to_string(&good).unwrap();
    let empty = text.replacen(
        &format!("format=\"ascii\">{}</DataArray>", vec!["0e0"; 24].join(" ")),
        "format=\"ascii\"></DataArray>",
        1,
    );
    assert_ne!(empty, text);
    let start = text.find("<Points>").unwrap();
    let end = text.find("</Points>").unwrap() + "</Points>".len();
    let no_points = format!("{}{}", &text[..start], &text[end..]);
    for (name, t) in [("empty.vtu", empty), ("nopoints.vtu", no_points)] {
        let f = d.join(name);
        std::fs::write(&f, t).unwrap();
        let e = vtk::load(&f, &names())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("not a readable VTK file"), "{name}: {e}");
    }
}

#[test]
fn the_fvpm_fluids_averaged_field_reads_back_as_an_axisymmetric_import() {
    // The FVPM fluid's averaged field (fluid::axisym::field) written as its ±2.5° VTK
    // wedge and read as an imported axisymmetric field: a linear stagnation flow u_r = a r,
    // u_z = −2 a z (divergence-free), p = p0 − b z, and gas (liquid fraction 0) where
    // r > 2 mm and z > 1 mm comes back at scene points within the wedge's cos 2.5° (1e-3)
    // and linear interpolation (exact for a linear field).
    use fluid::axisym::field::AxisymField;
    let (a, p0, b) = (3000.0, 4.0e4, 1.0e7);
    let r: Vec<f64> = (0..21).map(|k| k as f64 * 0.15e-3).collect();
    let z: Vec<f64> = (0..15).map(|k| k as f64 * 0.15e-3).collect();
    let mut f = AxisymField::uniform(r.clone(), z.clone(), [0.0; 2], 0.0);
    for (j, &zj) in z.iter().enumerate() {
        for (i, &ri) in r.iter().enumerate() {
            let n = f.index(i, j);
            f.velocity[n] = [a * ri, -2.0 * a * zj];
            f.pressure[n] = p0 - b * zj;
            f.liquid_fraction[n] = if ri > 2e-3 && zj > 1e-3 { 0.0 } else { 1.0 };
        }
    }
    let d = dir("fvpm_field");
    let path = d.join("jet.vtk");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    f.write_vtk(&mut out, 2.5).unwrap();
    out.flush().unwrap();
    drop(out);
    let names = FieldNames {
        volume_fraction: Some("alpha.water".into()),
        ..names()
    };
    let imp = vtk::load(&path, &names).unwrap();
    let placed = Placed::new(imp.field, [0.0; 3], [0.0, 1.0, 0.0], true, &imp.points).unwrap();
    let mut rng = 5u64;
    let (mut worst_u, mut worst_p) = (0.0f64, 0.0f64);
    let scale = a * 3e-3;
    for _ in 0..300 {
        let (rr, phi, zz) = (
            2.9e-3 * lcg(&mut rng).sqrt(),
            std::f64::consts::TAU * lcg(&mut rng),
            2.0e-3 * lcg(&mut rng),
        );
        let x = [rr * phi.cos(), rr * phi.sin(), zz];
        let s = placed.sample(x, 0.0);
        let want = [a * x[0], a * x[1], -2.0 * a * zz];
        for c in 0..3 {
            worst_u = worst_u.max((s.velocity[c] - want[c]).abs() / scale);
        }
        if let Some(p) = placed.pressure(x) {
            worst_p = worst_p.max((p - (p0 - b * zz)).abs() / p0);
        }
        // Away from the cells that straddle the surface the water and the gas are clear.
        if rr > 2.3e-3 && zz > 1.3e-3 {
            assert!(s.liquid_fraction < 1e-9, "{x:?}: {}", s.liquid_fraction);
        }
        if rr < 1.8e-3 || zz < 0.8e-3 {
            assert!(
                (s.liquid_fraction - 1.0).abs() < 1e-9,
                "{x:?}: {}",
                s.liquid_fraction
            );
        }
    }
    assert!(worst_u < 2e-3, "velocity: {worst_u} of the speed scale");
    assert!(worst_p < 1e-9, "pressure: {worst_p}");
}
