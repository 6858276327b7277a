//! Reading the flow fields CFD codes write, through the `vtkio` crate: VTK XML (`.vtu`
//! unstructured, `.vts` structured, `.vtr` rectilinear, `.vti` image, their parallel
//! `.pvtu`/`.pvts`/`.pvtr`/`.pvti` pieces; inline base64, appended raw or base64 data,
//! zlib-compressed or not, UInt32 or UInt64 headers) and legacy VTK (`.vtk`, ASCII or
//! binary; STRUCTURED_POINTS, RECTILINEAR_GRID, STRUCTURED_GRID, UNSTRUCTURED_GRID), with
//! point or cell data; a multiblock `.vtm` reads every volume block it lists (surface
//! `.vtp` blocks, the boundary patches, are skipped), merged into one mesh.
//!
//! Not read (refused by name): LZ4 or LZMA compression, polyhedral cells (write them
//! decomposed), 2-D cells and PolyData (no volume), quadratic cells.
//!
//! Single-piece image and rectilinear grids keep the fast trilinear [`Gridded`] lookup;
//! everything else becomes an [`Unstructured`] mesh.

use std::path::Path;

use super::mesh::{Array, FieldNames, MeshData, Turbulence, Unstructured};
use super::{FieldError, FlowField, Gridded};
use vtkio::model::{Attribute, Attributes, DataSet, Extent, Piece, VertexNumbers};

/// An imported field and what is known about it.
pub struct Imported {
    /// The field, in the file's frame.
    pub field: Box<dyn FlowField>,
    /// The turbulence it carries.
    pub turbulence: Turbulence,
    /// Sample points of the file's domain (mesh points or grid corners), m: where the
    /// importer looks for the plane of a wedge.
    pub points: Vec<[f64; 3]>,
    /// What was read, e.g. "unstructured, 12000 cells → 36000 tetrahedra".
    pub description: String,
}

fn bad(path: &str, reason: String) -> FieldError {
    FieldError::Bad {
        path: path.into(),
        line: 0,
        reason,
    }
}

/// Reads a field file by its extension (`.csv`, `.vtk`, VTK XML, `.vtm`).
pub fn load(path: &Path, names: &FieldNames) -> Result<Imported, FieldError> {
    let p = path.display().to_string();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if ext == "csv" {
        let g = Gridded::from_csv(path)?;
        let points = g.corners();
        let turbulence = if g.turbulent() {
            Turbulence::KEpsilon
        } else {
            Turbulence::Laminar
        };
        let description = format!("rectilinear CSV grid, {} points", g.len());
        return Ok(Imported {
            field: Box::new(g),
            turbulence,
            points,
            description,
        });
    }
    if !path.exists() {
        return Err(FieldError::Io {
            path: p,
            cause: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    let mesh = if ext == "vtm" {
        multiblock(path)?
    } else {
        match read_vtk(path)? {
            Read::Grid(axes, data) => {
                return grid(axes, data, names, &p);
            }
            Read::Mesh(m) => m,
        }
    };
    let cells = mesh.cell_types.len();
    let names = resolved(&mesh.point_data, &mesh.cell_data, names);
    let u = Unstructured::new(mesh, &names, &p)?;
    Ok(Imported {
        turbulence: u.turbulence(),
        points: u.points().to_vec(),
        description: format!(
            "unstructured, {cells} cells → {} tetrahedra",
            u.tetrahedra()
        ),
        field: Box::new(u),
    })
}

/// The velocity array's name: the scene's when it names one (strictly), else `U`, else
/// `velocity`, else the only 3-component array.
fn resolved(point: &[Array], cell: &[Array], names: &FieldNames) -> FieldNames {
    let mut n = names.clone();
    let all = || point.iter().chain(cell);
    if n.velocity.is_empty() {
        n.velocity = "U".into();
    } else {
        return n;
    }
    if !all().any(|a| a.name == n.velocity) {
        let three: Vec<&Array> = all().filter(|a| a.components == 3).collect();
        if let Some(a) = ["U", "velocity"]
            .iter()
            .find_map(|c| three.iter().find(|a| a.name == *c))
            .or((three.len() == 1).then(|| &three[0]))
        {
            n.velocity = a.name.clone();
        }
    }
    n
}

enum Read {
    /// A rectilinear grid (axes) with its point data.
    Grid([Vec<f64>; 3], Vec<Array>),
    Mesh(MeshData),
}

fn arrays(a: Attributes, path: &str) -> Result<(Vec<Array>, Vec<Array>), FieldError> {
    let conv = |list: Vec<Attribute>| -> Result<Vec<Array>, FieldError> {
        let mut out = Vec::new();
        for at in list {
            match at {
                Attribute::DataArray(d) => {
                    let components = d.elem.num_comp() as usize;
                    let values = d
                        .data
                        .cast_into::<f64>()
                        .ok_or_else(|| bad(path, format!("array {:?}: not numeric", d.name)))?;
                    out.push(Array {
                        name: d.name,
                        components,
                        values,
                    });
                }
                Attribute::Field { data_array, .. } => {
                    for d in data_array {
                        let values = d.data.cast_into::<f64>().ok_or_else(|| {
                            bad(path, format!("field array {:?}: not numeric", d.name))
                        })?;
                        out.push(Array {
                            name: d.name,
                            components: d.elem as usize,
                            values,
                        });
                    }
                }
            }
        }
        Ok(out)
    };
    Ok((conv(a.point)?, conv(a.cell)?))
}

fn points3(v: Vec<f64>, path: &str) -> Result<Vec<[f64; 3]>, FieldError> {
    if !v.len().is_multiple_of(3) {
        return Err(bad(
            path,
            format!("{} point coordinates: not a multiple of 3", v.len()),
        ));
    }
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

fn ranges(e: Extent) -> [std::ops::RangeInclusive<i32>; 3] {
    // Legacy dimensions count points: 0..=n − 1 (vtkio's `into_ranges` gives 0..=n).
    match e {
        Extent::Dims(d) => d.map(|n| 0..=(n as i32 - 1)),
        Extent::Ranges(r) => r,
    }
}

/// The hexahedra of a structured block of `dims` points (x fastest).
fn structured_cells(dims: [usize; 3], path: &str) -> Result<MeshData, FieldError> {
    if dims.iter().any(|&d| d < 2) {
        return Err(bad(
            path,
            format!(
                "a {}×{}×{} structured grid has no 3-D cells (at least 2 points on every axis)",
                dims[0], dims[1], dims[2]
            ),
        ));
    }
    let id = |i: usize, j: usize, k: usize| (k * dims[1] + j) * dims[0] + i;
    let mut m = MeshData {
        offsets: vec![0],
        ..MeshData::default()
    };
    for k in 0..dims[2] - 1 {
        for j in 0..dims[1] - 1 {
            for i in 0..dims[0] - 1 {
                m.connectivity.extend([
                    id(i, j, k),
                    id(i + 1, j, k),
                    id(i + 1, j + 1, k),
                    id(i, j + 1, k),
                    id(i, j, k + 1),
                    id(i + 1, j, k + 1),
                    id(i + 1, j + 1, k + 1),
                    id(i, j + 1, k + 1),
                ]);
                m.offsets.push(m.connectivity.len());
                m.cell_types.push(12);
            }
        }
    }
    Ok(m)
}

fn piece<P: Clone>(p: Piece<P>, path: &str) -> Result<P, FieldError> {
    match p {
        Piece::Inline(b) => Ok(*b),
        Piece::Source(s, _) => Err(bad(path, format!("piece {s:?} was not loaded"))),
        Piece::Loaded(_) => Err(bad(path, "a nested data set in a piece".into())),
    }
}

/// Runs `f`, turning a panic inside it into an error (with the default panic message
/// silenced while it runs: the import happens before any other thread of the run).
fn guarded<T>(f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(hook);
    r.unwrap_or_else(|_| {
        Err(
            "not a readable VTK file: malformed (the VTK reader failed inside; an empty \
             data array or a piece without points)"
                .into(),
        )
    })
}

/// Base64 (standard alphabet, padded).
fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = ((b[0] as u32) << 16) | ((b[1] as u32) << 8) | b[2] as u32;
        for i in 0..4 {
            s.push(if i <= c.len() {
                T[((n >> (18 - 6 * i)) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    s
}

/// The value of attribute `name` in the start tag `tag`.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=");
    let at = tag.find(&key)? + key.len();
    let q = tag[at..].chars().next()?;
    if q != '"' && q != '\'' {
        return None;
    }
    let rest = &tag[at + 1..];
    rest.find(q).map(|e| &rest[..e])
}

/// `tag` without its attribute `name`.
fn without_attribute(tag: &str, name: &str) -> String {
    let key = format!(" {name}=");
    let Some(at) = tag.find(&key) else {
        return tag.to_string();
    };
    let v = at + key.len();
    let q = tag[v..].chars().next().unwrap_or('"');
    if q != '"' && q != '\'' {
        return tag.to_string();
    }
    let end = tag[v + 1..].find(q).map_or(tag.len(), |e| v + 2 + e);
    format!("{}{}", &tag[..at], &tag[end..])
}

fn unbase64(text: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(text.len() * 3 / 4);
    let mut acc = 0u32;
    let mut bits = 0;
    for &c in text {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' | b' ' | b'\n' | b'\r' | b'\t' => continue,
            _ => return Err(format!("byte {c:#04x} is not base64")),
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Ok(out)
}

/// Characters of base64 that encode `n` bytes.
fn b64_len(n: usize) -> usize {
    n.div_ceil(3) * 4
}

/// Where a data array's bytes are and how they are written.
struct Source<'a> {
    /// Raw bytes, or base64 text.
    data: &'a [u8],
    base64: bool,
    /// Header integer size, bytes.
    hs: usize,
    zlib: bool,
}

impl Source<'_> {
    fn word(b: &[u8], at: usize, hs: usize) -> Result<usize, String> {
        let w = b
            .get(at..at + hs)
            .ok_or_else(|| format!("data ends inside a header at byte {at}"))?;
        Ok(if hs == 8 {
            u64::from_le_bytes(w.try_into().expect("8 bytes")) as usize
        } else {
            u32::from_le_bytes(w.try_into().expect("4 bytes")) as usize
        })
    }

    /// Bytes `[at, at + n)` of the encoded stream, decoded; for base64, `at` counts
    /// characters and `n` bytes.
    fn take(&self, at: usize, n: usize) -> Result<(Vec<u8>, usize), String> {
        if self.base64 {
            let chars = b64_len(n);
            let t = self
                .data
                .get(at..at + chars)
                .ok_or("base64 data ends early")?;
            let mut d = unbase64(t)?;
            d.truncate(n);
            Ok((d, chars))
        } else {
            let t = self.data.get(at..at + n).ok_or("data ends early")?;
            Ok((t.to_vec(), n))
        }
    }

    /// The uncompressed bytes of the array starting at `at`.
    fn array(&self, at: usize) -> Result<Vec<u8>, String> {
        let hs = self.hs;
        if !self.zlib {
            let (h, _) = self.take(at, hs)?;
            let n = Self::word(&h, 0, hs)?;
            let (all, _) = self.take(at, hs + n)?;
            return Ok(all[hs..].to_vec());
        }
        // VTK's compressed layout: [blocks, block size, last block size, compressed
        // sizes...], then the blocks; in base64 the header and the blocks are encoded
        // separately.
        let (h, _) = self.take(at, hs)?;
        let blocks = Self::word(&h, 0, hs)?;
        let header = (3 + blocks) * hs;
        let (h, used) = self.take(at, header)?;
        let sizes: Vec<usize> = (0..blocks)
            .map(|b| Self::word(&h, (3 + b) * hs, hs))
            .collect::<Result<_, _>>()?;
        let total: usize = sizes.iter().sum();
        let (z, _) = self.take(at + used, total)?;
        let mut out = Vec::new();
        let mut pos = 0;
        for n in sizes {
            let mut d = flate2::read::ZlibDecoder::new(&z[pos..pos + n]);
            std::io::Read::read_to_end(&mut d, &mut out).map_err(|e| format!("zlib: {e}"))?;
            pos += n;
        }
        Ok(out)
    }
}

/// `vtkio` reads inline and appended base64 data uncompressed, but neither compressed
/// inline data nor raw appended bytes (ParaView's default, which are not XML). Rewrites
/// every such array inline, uncompressed (`format="binary"`, base64), which it reads;
/// `None` when the file needs no rewrite.
fn normalise_xml(bytes: &[u8]) -> Result<Option<Vec<u8>>, String> {
    let find = |hay: &[u8], pat: &[u8], from: usize| {
        hay.get(from..)?
            .windows(pat.len())
            .position(|w| w == pat)
            .map(|i| i + from)
    };
    let head_end = find(bytes, b"<VTKFile", 0)
        .and_then(|v| find(bytes, b">", v).map(|e| (v, e)))
        .ok_or("no VTKFile element")?;
    let file_tag = String::from_utf8_lossy(&bytes[head_end.0..head_end.1]).to_string();
    let zlib = match attribute(&file_tag, "compressor") {
        None | Some("") => false,
        Some("vtkZLibDataCompressor") => true,
        Some(c) => {
            return Err(format!(
                "compressor {c:?} is not read (zlib only; write uncompressed or zlib data)"
            ));
        }
    };
    let hs = match attribute(&file_tag, "header_type") {
        Some("UInt64") => 8,
        None | Some("UInt32") => 4,
        Some(t) => return Err(format!("header_type {t:?}")),
    };
    let appended = match find(bytes, b"<AppendedData", 0) {
        Some(tag) => {
            let tag_end = find(bytes, b">", tag).ok_or("unterminated AppendedData tag")?;
            let head = String::from_utf8_lossy(&bytes[tag..tag_end]).to_string();
            let raw = attribute(&head, "encoding") == Some("raw");
            let start = find(bytes, b"_", tag_end).ok_or("AppendedData without its '_' mark")? + 1;
            let end = bytes
                .windows(b"</AppendedData>".len())
                .rposition(|w| w == b"</AppendedData>")
                .ok_or("no </AppendedData>")?;
            Some((tag, start, end, raw))
        }
        None => None,
    };
    if !zlib && !appended.is_some_and(|a| a.3) {
        return Ok(None);
    }
    let xml_end = appended.map_or(bytes.len(), |a| a.0);
    let xml = std::str::from_utf8(&bytes[..xml_end]).map_err(|_| "the XML part is not UTF-8")?;
    let app = appended.map(|(_, start, end, raw)| Source {
        data: &bytes[start..end],
        base64: !raw,
        hs,
        zlib,
    });
    let header = |n: usize| -> Vec<u8> {
        if hs == 8 {
            (n as u64).to_le_bytes().to_vec()
        } else {
            (n as u32).to_le_bytes().to_vec()
        }
    };
    let mut out = String::with_capacity(xml.len() * 2);
    let mut rest = xml;
    while let Some(i) = rest.find("<DataArray") {
        out.push_str(&rest[..i]);
        let t = &rest[i..];
        let close = t.find('>').ok_or("unterminated DataArray tag")?;
        let open_tag = &t[..=close];
        rest = &t[close + 1..];
        let self_closing = open_tag.ends_with("/>");
        let data = match attribute(open_tag, "format") {
            Some("appended") => {
                let offset: usize = attribute(open_tag, "offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or("an appended DataArray without a numeric offset")?;
                app.as_ref()
                    .ok_or("an appended DataArray but no AppendedData")?
                    .array(offset)?
            }
            Some("binary") if zlib => {
                let end = rest.find("</DataArray>").ok_or("no </DataArray>")?;
                let text = rest[..end].trim();
                let d = Source {
                    data: text.as_bytes(),
                    base64: true,
                    hs,
                    zlib,
                }
                .array(0)?;
                rest = &rest[end..];
                d
            }
            _ => {
                out.push_str(open_tag);
                continue;
            }
        };
        let mut block = header(data.len());
        block.extend(&data);
        let attrs = without_attribute(
            open_tag.trim_end_matches('>').trim_end_matches('/'),
            "offset",
        )
        .replace("\"appended\"", "\"binary\"")
        .replace("'appended'", "'binary'");
        out.push_str(&format!("{attrs}>{}</DataArray>", base64(&block)));
        if !self_closing {
            let end_tag = rest.find("</DataArray>").ok_or("no </DataArray>")?;
            rest = &rest[end_tag + "</DataArray>".len()..];
        }
    }
    out.push_str(rest);
    if let Some((_, _, end, _)) = appended {
        out.push_str(&String::from_utf8_lossy(
            &bytes[end + "</AppendedData>".len()..],
        ));
    }
    let out = out.replacen(&file_tag, &without_attribute(&file_tag, "compressor"), 1);
    Ok(Some(out.into_bytes()))
}

fn read_vtk(path: &Path) -> Result<Read, FieldError> {
    let p = path.display().to_string();
    let xml_ext = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| !e.eq_ignore_ascii_case("vtk"));
    let rewritten = if xml_ext {
        let bytes = std::fs::read(path).map_err(|e| FieldError::Io {
            path: p.clone(),
            cause: e,
        })?;
        normalise_xml(&bytes).map_err(|e| bad(&p, format!("its data: {e}")))?
    } else {
        None
    };
    // vtkio 0.6.3 panics on some malformed files (an empty ASCII DataArray, a piece
    // without Points: found by the fuzzer): a panic there is a malformed file, reported as
    // such (the panic's own message silenced).
    let parsed = guarded(|| {
        let mut vtk = match rewritten {
            Some(b) => vtkio::Vtk::parse_xml(std::io::Cursor::new(b)).map(|mut v| {
                v.file_path = Some(path.to_path_buf());
                v
            }),
            None => vtkio::Vtk::import(path),
        }
        .map_err(|e| format!("not a readable VTK file: {e}"))?;
        vtk.load_all_pieces()
            .map_err(|e| format!("its pieces: {e}"))?;
        Ok(vtk)
    })
    .map_err(|e| bad(&p, e))?;
    let vtk = parsed;
    match vtk.data {
        DataSet::ImageData {
            origin,
            spacing,
            pieces,
            ..
        } => {
            let mut mesh = MeshData::default();
            let single = pieces.len() == 1;
            for pc in pieces {
                let pc = piece(pc, &p)?;
                let r = ranges(pc.extent);
                let axes: [Vec<f64>; 3] = std::array::from_fn(|d| {
                    r[d].clone()
                        .map(|i| origin[d] as f64 + i as f64 * spacing[d] as f64)
                        .collect()
                });
                let (pd, cd) = arrays(pc.data, &p)?;
                if single && cd.is_empty() {
                    return Ok(Read::Grid(axes, pd));
                }
                mesh.append(grid_mesh(&axes, pd, cd, &p)?);
            }
            Ok(Read::Mesh(mesh))
        }
        DataSet::RectilinearGrid { pieces, .. } => {
            let single = pieces.len() == 1;
            let mut mesh = MeshData::default();
            for pc in pieces {
                let pc = piece(pc, &p)?;
                let c = pc.coords;
                let axis = |b: vtkio::IOBuffer| {
                    b.cast_into::<f64>()
                        .ok_or_else(|| bad(&p, "coordinates not numeric".into()))
                };
                let axes = [axis(c.x)?, axis(c.y)?, axis(c.z)?];
                let (pd, cd) = arrays(pc.data, &p)?;
                if single && cd.is_empty() {
                    return Ok(Read::Grid(axes, pd));
                }
                mesh.append(grid_mesh(&axes, pd, cd, &p)?);
            }
            Ok(Read::Mesh(mesh))
        }
        DataSet::StructuredGrid { pieces, .. } => {
            let mut mesh = MeshData::default();
            for pc in pieces {
                let pc = piece(pc, &p)?;
                let d = pc.extent.into_dims().map(|v| v as usize);
                let mut m = structured_cells(d, &p)?;
                m.points = points3(
                    pc.points
                        .cast_into::<f64>()
                        .ok_or_else(|| bad(&p, "points not numeric".into()))?,
                    &p,
                )?;
                (m.point_data, m.cell_data) = arrays(pc.data, &p)?;
                mesh.append(m);
            }
            Ok(Read::Mesh(mesh))
        }
        DataSet::UnstructuredGrid { pieces, .. } => {
            let mut mesh = MeshData::default();
            for pc in pieces {
                let pc = piece(pc, &p)?;
                let mut m = MeshData {
                    points: points3(
                        pc.points
                            .cast_into::<f64>()
                            .ok_or_else(|| bad(&p, "points not numeric".into()))?,
                        &p,
                    )?,
                    cell_types: pc.cells.types.iter().map(|t| *t as u8).collect(),
                    ..MeshData::default()
                };
                match pc.cells.cell_verts {
                    VertexNumbers::Legacy { vertices, .. } => {
                        let mut i = 0;
                        m.offsets.push(0);
                        while i < vertices.len() {
                            let n = vertices[i] as usize;
                            let cell = vertices
                                .get(i + 1..i + 1 + n)
                                .ok_or_else(|| bad(&p, "CELLS list ends inside a cell".into()))?;
                            m.connectivity.extend(cell.iter().map(|&v| v as usize));
                            m.offsets.push(m.connectivity.len());
                            i += 1 + n;
                        }
                    }
                    VertexNumbers::XML {
                        connectivity,
                        offsets,
                    } => {
                        m.connectivity = connectivity.iter().map(|&v| v as usize).collect();
                        m.offsets = std::iter::once(0)
                            .chain(offsets.iter().map(|&o| o as usize))
                            .collect();
                    }
                }
                if m.offsets.len() != m.cell_types.len() + 1 {
                    return Err(bad(
                        &p,
                        format!(
                            "{} cells but {} cell types",
                            m.offsets.len() - 1,
                            m.cell_types.len()
                        ),
                    ));
                }
                (m.point_data, m.cell_data) = arrays(pc.data, &p)?;
                mesh.append(m);
            }
            Ok(Read::Mesh(mesh))
        }
        DataSet::PolyData { .. } => Err(bad(
            &p,
            "PolyData (surfaces: points, lines, polygons) holds no volume field; give the \
             volume mesh (OpenFOAM: the internal .vtu)"
                .into(),
        )),
        DataSet::Field { .. } => Err(bad(&p, "a FIELD data set has no geometry".into())),
    }
}

/// A rectilinear grid as hexahedra (for multi-piece grids and cell data).
fn grid_mesh(
    axes: &[Vec<f64>; 3],
    pd: Vec<Array>,
    cd: Vec<Array>,
    path: &str,
) -> Result<MeshData, FieldError> {
    let dims = [axes[0].len(), axes[1].len(), axes[2].len()];
    let mut m = structured_cells(dims, path)?;
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                m.points.push([axes[0][i], axes[1][j], axes[2][k]]);
            }
        }
    }
    m.point_data = pd;
    m.cell_data = cd;
    Ok(m)
}

/// A single rectilinear grid with point data: the trilinear lookup.
fn grid(
    axes: [Vec<f64>; 3],
    pd: Vec<Array>,
    names: &FieldNames,
    path: &str,
) -> Result<Imported, FieldError> {
    let dims = [axes[0].len(), axes[1].len(), axes[2].len()];
    for d in 0..3 {
        if dims[d] < 2 {
            return Err(bad(
                path,
                format!("axis {d}: {} coordinates (at least 2 needed)", dims[d]),
            ));
        }
        if axes[d]
            .windows(2)
            .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(bad(path, format!("axis {d}: coordinates not increasing")));
        }
    }
    let n = dims[0] * dims[1] * dims[2];
    let names = resolved(&pd, &[], names);
    let get = |name: &str, comps: usize| -> Result<Option<&[f64]>, FieldError> {
        match pd.iter().find(|a| a.name == name) {
            None => Ok(None),
            Some(a) if a.components == comps && a.values.len() == comps * n => Ok(Some(&a.values)),
            Some(a) => Err(bad(
                path,
                format!(
                    "array {name:?}: {} components × {} values, the grid has {n} points",
                    a.components,
                    a.values.len() / a.components.max(1)
                ),
            )),
        }
    };
    let u = get(&names.velocity, 3)?.ok_or_else(|| {
        bad(
            path,
            format!(
                "no velocity array {:?} (3 components) in the point data; the file has: {}",
                names.velocity,
                pd.iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })?;
    let k = get("k", 1)?;
    let (turbulence, eps) =
        Turbulence::of(k, get("epsilon", 1)?, get("omega", 1)?).map_err(|e| bad(path, e))?;
    let alpha = match &names.volume_fraction {
        Some(a) => Some(get(a, 1)?.ok_or_else(|| {
            bad(
                path,
                format!("no volume-fraction array {a:?} in the point data"),
            )
        })?),
        None => None,
    };
    if let Some(i) = (0..n).find(|&i| {
        !(u[3 * i..3 * i + 3].iter().all(|v| v.is_finite())
            && k.is_none_or(|k| k[i].is_finite())
            && eps.as_ref().is_none_or(|e| e[i].is_finite())
            && alpha.is_none_or(|a| a[i].is_finite()))
    }) {
        return Err(bad(path, format!("point {i}: a non-finite value")));
    }
    let g = Gridded::from_vtk_order(axes, u, k, eps.as_deref(), alpha);
    let points = g.corners();
    Ok(Imported {
        field: Box::new(g),
        turbulence,
        points,
        description: format!(
            "rectilinear VTK grid, {}×{}×{} points",
            dims[0], dims[1], dims[2]
        ),
    })
}

/// The volume blocks a `.vtm` lists (`file="..."` of its DataSet elements, relative to
/// it), merged; `.vtp` surface blocks are skipped.
fn multiblock(path: &Path) -> Result<MeshData, FieldError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| FieldError::Io {
        path: p.clone(),
        cause: e,
    })?;
    if !text.contains("vtkMultiBlockDataSet") {
        return Err(bad(
            &p,
            "not a VTK multiblock file (no vtkMultiBlockDataSet)".into(),
        ));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut mesh = MeshData::default();
    let mut blocks = 0;
    for part in text.split("<DataSet").skip(1) {
        let head = part.split('>').next().unwrap_or_default();
        let Some(f) = head
            .split("file=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
        else {
            continue;
        };
        let file = dir.join(f);
        if file
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("vtp") || e.eq_ignore_ascii_case("pvtp"))
        {
            continue;
        }
        match read_vtk(&file)? {
            Read::Grid(axes, pd) => mesh.append(grid_mesh(&axes, pd, Vec::new(), &p)?),
            Read::Mesh(m) => mesh.append(m),
        }
        blocks += 1;
    }
    if blocks == 0 {
        return Err(bad(
            &p,
            "no volume block (only surfaces, or no file= entries)".into(),
        ));
    }
    Ok(mesh)
}
