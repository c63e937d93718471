//! The PLY reader: ASCII, binary little-endian and binary big-endian.
//!
//! ply-rs-bw parses the header and decodes the binary payload. We drive the payload one
//! element at a time rather than calling its `read_payload`, so that the positions and
//! triangles go straight into flat arrays (no per-vertex map), so that a truncated file
//! is reported as "declares N vertices but the file ends after K", and so that elements
//! after `vertex` and `face` are not read at all. The ASCII payload is tokenised here:
//! the crate's ASCII grammar refuses `nan`, `inf`, `.5` and `5.`, and the first two must
//! reach the later finiteness check as values.
//!
//! Needed: a `vertex` element with scalar `x`, `y`, `z` properties of any type (converted
//! to f64), and a `face` element with a `vertex_indices` (or `vertex_index`) list of any
//! integer types. Everything else, properties and elements, is read past and ignored.
//! In ASCII, blank lines are skipped, so an element without properties takes no line.
//!
//! Bounds: the header is read here, at most [`MAX_PLY_HEADER_BYTES`], before the crate
//! parses it (its own reader would buffer a line without end); an ASCII list's length
//! must fit its declared count type (`uchar`: at most 255), as it must in binary; and
//! when the file's size is known ([`super::read_mesh`]), a header whose element counts
//! need more bytes than the file holds after it is refused before any payload is read.

use super::{check_index, reserve_for, too_few_corners, MeshArrays, TextLines, TriangleSink};
use crate::error::{Error, Result};
use ply_rs_bw::parser::{ParseError, Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};
use std::io::{BufRead, ErrorKind, Read};

/// The names a face's index list goes by: `vertex_indices` is the specification's,
/// `vertex_index` is what some writers use.
const INDEX_LIST_NAMES: [&str; 2] = ["vertex_indices", "vertex_index"];

/// The longest PLY header read, in bytes. Real headers take a few hundred bytes, a few
/// KiB with long comments; past this the file is refused rather than buffered.
pub const MAX_PLY_HEADER_BYTES: usize = 256 << 10;

/// Reads a PLY mesh (see the module doc for what is needed and what is ignored).
pub fn read_ply<R: BufRead>(reader: R) -> Result<MeshArrays> {
    read_ply_sized(reader, None)
}

/// [`read_ply`] of a file of `file_size` bytes, when known: a header that declares more
/// data than the file holds is refused before the payload is read.
pub(super) fn read_ply_sized<R: BufRead>(
    mut reader: R,
    file_size: Option<u64>,
) -> Result<MeshArrays> {
    let header_bytes = read_header_bytes(&mut reader)?;
    let header_len = header_bytes.len() as u64;
    // The crate parses the bounded copy; chained, whatever of it the crate does not take
    // as header stays in front of the payload.
    let mut reader = Reader::new(std::io::Cursor::new(header_bytes).chain(reader));
    let header = Parser::<Ignored>::new()
        .read_header(&mut reader)
        .map_err(|e| crate_error("header", &e))?;
    let layout = Layout::of(&header)?;
    if let Some(size) = file_size {
        check_size(&header, &layout, size.saturating_sub(header_len))?;
    }
    // The crate counts the lines it consumed: the first payload line is `line()`.
    let header_lines = reader.line().saturating_sub(1);
    let mut payload = match header.encoding {
        Encoding::Ascii => Payload::Ascii(TextLines::new(reader.into_inner(), "PLY", header_lines)),
        Encoding::BinaryLittleEndian => Payload::Binary(reader.into_inner(), Endian::Little),
        Encoding::BinaryBigEndian => Payload::Binary(reader.into_inner(), Endian::Big),
    };

    let mut positions = Vec::new();
    let mut sink = TriangleSink::default();
    let (mut have_vertices, mut have_faces) = (false, false);
    for element in header.elements.values() {
        if have_vertices && have_faces {
            break; // The rest of the file is not needed.
        }
        if element.name == "vertex" {
            positions.reserve_exact(3 * reserve_for(element.count));
            for vertex in 0..element.count {
                positions.extend_from_slice(&payload.vertex(element, vertex)?);
            }
            have_vertices = true;
        } else if element.name == "face" {
            sink = TriangleSink::with_faces(element.count);
            let mut corners = Vec::new();
            for face in 0..element.count {
                let raw = payload.face(element, face, layout.index_list)?;
                if let Some(message) = too_few_corners(face, raw.len()) {
                    return Err(format_error(message));
                }
                corners.clear();
                for &r in &raw {
                    let index = check_index(r, layout.vertex_count)
                        .map_err(|m| format_error(format!("face {face}: {m}")))?;
                    corners.push(index);
                }
                sink.push(&corners);
            }
            have_faces = true;
        } else if !element.properties.is_empty() {
            // An element without properties holds no data (no bytes, and in ASCII only
            // blank lines, which are skipped): iterating its count, which may be 10^15,
            // would only spin.
            for item in 0..element.count {
                payload.skip(element, item)?;
            }
        }
    }
    Ok(sink.finish(positions))
}

fn format_error(message: String) -> Error {
    Error::Format(format!("PLY: {message}"))
}

/// The header's bytes through its `end_header` line (or all there is, if the file ends
/// first: the crate then says what is missing), at most [`MAX_PLY_HEADER_BYTES`].
fn read_header_bytes<R: BufRead>(reader: &mut R) -> Result<Vec<u8>> {
    let mut header = Vec::new();
    loop {
        let start = header.len();
        let budget = (MAX_PLY_HEADER_BYTES - start) as u64 + 1;
        let read = (&mut *reader)
            .take(budget)
            .read_until(b'\n', &mut header)
            .map_err(|e| Error::Io(format!("PLY: header: read error: {e}")))?;
        if read == 0 {
            return Ok(header);
        }
        if header.len() > MAX_PLY_HEADER_BYTES {
            return Err(format_error(format!(
                "header: no 'end_header' within {MAX_PLY_HEADER_BYTES} bytes (is this a PLY file?)"
            )));
        }
        if header[start..].trim_ascii() == b"end_header" {
            return Ok(header);
        }
    }
}

/// Refuses a header whose elements, up to the last one read, need more than `available`
/// payload bytes: the smallest each item can take (binary: its scalars and list counts;
/// ASCII: one digit and a separator per value), a face's index list at least 3 corners.
fn check_size(header: &Header, layout: &Layout, available: u64) -> Result<()> {
    let binary = header.encoding != Encoding::Ascii;
    let value_bytes = |t: &ScalarType| -> u64 {
        if !binary {
            return 2;
        }
        match t {
            ScalarType::Char | ScalarType::UChar => 1,
            ScalarType::Short | ScalarType::UShort => 2,
            ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
            ScalarType::Double => 8,
        }
    };
    let mut needed = 0u64;
    let (mut have_vertices, mut have_faces) = (false, false);
    for element in header.elements.values() {
        if have_vertices && have_faces {
            break; // Not read (see `read_ply_sized`).
        }
        let mut item = 0u64;
        for (name, property) in &element.properties {
            item += match &property.data_type {
                PropertyType::Scalar(t) => value_bytes(t),
                PropertyType::List(count, value) => {
                    let corners = u64::from(element.name == "face" && name == layout.index_list);
                    value_bytes(count) + 3 * corners * value_bytes(value)
                }
            };
        }
        needed = needed.saturating_add((element.count as u64).saturating_mul(item));
        have_vertices |= element.name == "vertex";
        have_faces |= element.name == "face";
    }
    // An ASCII file's last value may lack its end of line.
    if needed > available.saturating_add(u64::from(!binary)) {
        let count = |name: &str| header.elements.get(name).map_or(0, |e| e.count);
        return Err(format_error(format!(
            "header declares {} vertices and {} faces, at least {needed} bytes of data, \
             but the file has {available} bytes after the header",
            count("vertex"),
            count("face")
        )));
    }
    Ok(())
}

/// Maps an error of ply-rs-bw: malformed data is a format error, anything else came from
/// reading the stream. Its multi-line messages are folded onto one line.
fn crate_error(part: &str, error: &ParseError) -> Error {
    let message = format!(
        "PLY: {part}: {}",
        error.to_string().replace("\n\t", "; ").replace('\n', "")
    );
    match error.kind() {
        ErrorKind::InvalidInput | ErrorKind::InvalidData | ErrorKind::UnexpectedEof => {
            Error::Format(message)
        }
        _ => Error::Io(message),
    }
}

/// What `read_ply` needs from the header, checked before any payload is read.
struct Layout {
    vertex_count: usize,
    index_list: &'static str,
}

impl Layout {
    fn of(header: &Header) -> Result<Layout> {
        let vertex = header
            .elements
            .get("vertex")
            .ok_or_else(|| format_error("the header declares no 'vertex' element".to_string()))?;
        for axis in ["x", "y", "z"] {
            match vertex.properties.get(axis).map(|p| &p.data_type) {
                Some(PropertyType::Scalar(_)) => {}
                Some(PropertyType::List(..)) => {
                    return Err(format_error(format!(
                        "vertex property '{axis}' is a list, expected a number"
                    )))
                }
                None => {
                    return Err(format_error(format!(
                        "the 'vertex' element has no '{axis}' property"
                    )))
                }
            }
        }
        // Triangle indices are u32: more vertices could not all be addressed. Checked
        // here, an absurd count fails at once instead of after reading the whole file.
        if u32::try_from(vertex.count).is_err() {
            return Err(format_error(format!(
                "header declares {} vertices, more than 32-bit indices can address",
                vertex.count
            )));
        }
        let face = header.elements.get("face").ok_or_else(|| {
            format_error(
                "the header declares no 'face' element (a point cloud is not a mesh)".to_string(),
            )
        })?;
        let mut lists = INDEX_LIST_NAMES
            .into_iter()
            .filter_map(|name| face.properties.get(name).map(|p| (name, &p.data_type)));
        let Some((name, data_type)) = lists.next() else {
            return Err(format_error(
                "the 'face' element has no 'vertex_indices' (or 'vertex_index') list".to_string(),
            ));
        };
        if lists.next().is_some() {
            return Err(format_error(
                "the 'face' element has both 'vertex_indices' and 'vertex_index'".to_string(),
            ));
        }
        match data_type {
            PropertyType::List(count, item) if is_integer(count) && is_integer(item) => {}
            other => {
                return Err(format_error(format!(
                    "face property '{name}' must be a list of integers with an integer count, found {other:?}"
                )))
            }
        }
        Ok(Layout {
            vertex_count: vertex.count,
            index_list: name,
        })
    }
}

fn is_integer(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

#[derive(Debug, Clone, Copy)]
enum Endian {
    Little,
    Big,
}

/// The payload after the header, read one element at a time.
enum Payload<R> {
    Ascii(TextLines<R>),
    Binary(R, Endian),
}

impl<R: BufRead> Payload<R> {
    /// Reads vertex `index` of `element` and returns its x, y, z.
    fn vertex(&mut self, element: &ElementDef, index: usize) -> Result<[f64; 3]> {
        match self {
            Payload::Binary(reader, endian) => {
                let v: VertexRecord = read_binary(reader, *endian, element, index)?;
                Ok(v.xyz)
            }
            Payload::Ascii(lines) => {
                let mut xyz = [0.0; 3];
                read_ascii(lines, element, index, |name, value| {
                    let axis = match name {
                        "x" => 0,
                        "y" => 1,
                        "z" => 2,
                        _ => return Ok(()),
                    };
                    match value {
                        AsciiValue::Scalar(token) => {
                            xyz[axis] = token
                                .parse()
                                .map_err(|_| format!("'{token}' is not a number"))?;
                        }
                        AsciiValue::List(_) => {} // Refused by `Layout::of` already.
                    }
                    Ok(())
                })?;
                Ok(xyz)
            }
        }
    }

    /// Reads face `index` of `element` and returns its list `index_list`, unchecked.
    fn face(&mut self, element: &ElementDef, index: usize, index_list: &str) -> Result<Vec<i64>> {
        match self {
            Payload::Binary(reader, endian) => {
                let f: FaceRecord = read_binary(reader, *endian, element, index)?;
                Ok(f.corners)
            }
            Payload::Ascii(lines) => {
                let mut corners = Vec::new();
                read_ascii(lines, element, index, |name, value| {
                    if let (true, AsciiValue::List(tokens)) = (name == index_list, value) {
                        for token in tokens {
                            let raw = token
                                .parse()
                                .map_err(|_| format!("'{token}' is not a vertex index"))?;
                            corners.push(raw);
                        }
                    }
                    Ok(())
                })?;
                Ok(corners)
            }
        }
    }

    /// Reads past item `index` of an element we do not use.
    fn skip(&mut self, element: &ElementDef, index: usize) -> Result<()> {
        match self {
            Payload::Binary(reader, endian) => {
                read_binary::<_, Ignored>(reader, *endian, element, index).map(|_| ())
            }
            Payload::Ascii(lines) => read_ascii(lines, element, index, |_, _| Ok(())),
        }
    }
}

/// How an element of our own is named in messages.
fn item_name(element: &ElementDef) -> (&str, String) {
    match element.name.as_str() {
        "vertex" => ("vertex", "vertices".to_string()),
        "face" => ("face", "faces".to_string()),
        other => (other, format!("'{other}' elements")),
    }
}

fn truncated(element: &ElementDef, index: usize) -> Error {
    let (_, plural) = item_name(element);
    format_error(format!(
        "header declares {} {plural} but the file ends after {index}",
        element.count
    ))
}

/// Decodes one binary element into `E` with ply-rs-bw.
fn read_binary<R: Read, E: PropertyAccess>(
    reader: &mut R,
    endian: Endian,
    element: &ElementDef,
    index: usize,
) -> Result<E> {
    let parser = Parser::<E>::new();
    let result = match endian {
        Endian::Little => parser.read_little_endian_element(reader, element),
        Endian::Big => parser.read_big_endian_element(reader, element),
    };
    result.map_err(|e| {
        if e.kind() == ErrorKind::UnexpectedEof {
            truncated(element, index)
        } else {
            let (singular, _) = item_name(element);
            crate_error(&format!("{singular} {index}"), &e)
        }
    })
}

/// One property's tokens on an ASCII element line.
enum AsciiValue<'a> {
    Scalar(&'a str),
    List(&'a [&'a str]),
}

/// Tokenises the next ASCII element line along the element's properties, handing each
/// property to `take`, whose error message gets the line and element in front. Tokens
/// past the last property are ignored, as ply-rs-bw does.
fn read_ascii<R: BufRead>(
    lines: &mut TextLines<R>,
    element: &ElementDef,
    index: usize,
    mut take: impl FnMut(&str, AsciiValue) -> std::result::Result<(), String>,
) -> Result<()> {
    let Some((line, text)) = lines.next_content()? else {
        return Err(truncated(element, index));
    };
    let (singular, _) = item_name(element);
    let at = |message: String| format_error(format!("line {line}: {singular} {index}: {message}"));
    let tokens: Vec<&str> = text.split_ascii_whitespace().collect();
    let mut next = 0;
    for (name, property) in &element.properties {
        let Some(&token) = tokens.get(next) else {
            return Err(at(format!("no value for property '{name}'")));
        };
        next += 1;
        let value = match property.data_type {
            PropertyType::Scalar(_) => AsciiValue::Scalar(token),
            PropertyType::List(ref count_type, _) => {
                let count: usize = token.parse().map_err(|_| {
                    at(format!(
                        "list length '{token}' of '{name}' is not a non-negative integer"
                    ))
                })?;
                // Binary cannot hold more than the count type does; ASCII must not either,
                // or a file would read differently once converted.
                let (type_name, max) = count_range(count_type);
                if count as u64 > max {
                    return Err(at(format!(
                        "list length {count} of '{name}' does not fit its declared count type \
                         {type_name} (at most {max})"
                    )));
                }
                let available = tokens.len() - next;
                if count > available {
                    return Err(at(format!(
                        "'{name}' declares {count} values but the line has {available} more"
                    )));
                }
                next += count;
                AsciiValue::List(&tokens[next - count..next])
            }
        };
        take(name, value).map_err(at)?;
    }
    Ok(())
}

/// A list count type's PLY name and largest value (a float count, which only an element
/// we skip may have, is not bounded).
fn count_range(t: &ScalarType) -> (&'static str, u64) {
    match t {
        ScalarType::Char => ("char", i8::MAX as u64),
        ScalarType::UChar => ("uchar", u8::MAX.into()),
        ScalarType::Short => ("short", i16::MAX as u64),
        ScalarType::UShort => ("ushort", u16::MAX.into()),
        ScalarType::Int => ("int", i32::MAX as u64),
        ScalarType::UInt => ("uint", u32::MAX.into()),
        ScalarType::Float | ScalarType::Double => ("float", u64::MAX),
    }
}

/// A binary element whose properties are all read past.
struct Ignored;

impl PropertyAccess for Ignored {
    fn new() -> Self {
        Ignored
    }
}

/// A binary `vertex` element: x, y, z of any scalar type, the rest ignored.
struct VertexRecord {
    xyz: [f64; 3],
}

impl VertexRecord {
    fn set(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        let axis = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.xyz[axis] = value;
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for VertexRecord {
    fn new() -> Self {
        VertexRecord { xyz: [0.0; 3] }
    }
    fn set_char(&mut self, name: &str, value: i8) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_uchar(&mut self, name: &str, value: u8) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_short(&mut self, name: &str, value: i16) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_ushort(&mut self, name: &str, value: u16) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_int(&mut self, name: &str, value: i32) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_uint(&mut self, name: &str, value: u32) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        self.set(name, value.into())
    }
    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set(name, value)
    }
}

/// A binary `face` element: its index list of any integer type, the rest ignored.
/// `Layout::of` made sure only one of the accepted names is declared.
struct FaceRecord {
    corners: Vec<i64>,
}

impl FaceRecord {
    fn set<T: Into<i64>>(&mut self, name: &str, values: Vec<T>) -> PropertyAccessResult {
        if !INDEX_LIST_NAMES.contains(&name) {
            return PropertyAccessResult::Ignored;
        }
        self.corners = values.into_iter().map(Into::into).collect();
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for FaceRecord {
    fn new() -> Self {
        FaceRecord {
            corners: Vec::new(),
        }
    }
    fn set_list_char(&mut self, name: &str, values: Vec<i8>) -> PropertyAccessResult {
        self.set(name, values)
    }
    fn set_list_uchar(&mut self, name: &str, values: Vec<u8>) -> PropertyAccessResult {
        self.set(name, values)
    }
    fn set_list_short(&mut self, name: &str, values: Vec<i16>) -> PropertyAccessResult {
        self.set(name, values)
    }
    fn set_list_ushort(&mut self, name: &str, values: Vec<u16>) -> PropertyAccessResult {
        self.set(name, values)
    }
    fn set_list_int(&mut self, name: &str, values: Vec<i32>) -> PropertyAccessResult {
        self.set(name, values)
    }
    fn set_list_uint(&mut self, name: &str, values: Vec<u32>) -> PropertyAccessResult {
        self.set(name, values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn format_message(bytes: &[u8]) -> String {
        match read_ply(bytes) {
            Err(Error::Format(m)) => m,
            other => panic!("expected a format error, got {other:?}"),
        }
    }

    /// Builds a binary PLY payload value by value, in either byte order.
    struct Binary {
        bytes: Vec<u8>,
        big: bool,
    }

    impl Binary {
        fn new(header: &str, big: bool) -> Binary {
            Binary {
                bytes: header.as_bytes().to_vec(),
                big,
            }
        }
        fn put(&mut self, le: &[u8], be: &[u8]) -> &mut Binary {
            self.bytes.extend_from_slice(if self.big { be } else { le });
            self
        }
        fn f32(&mut self, v: f32) -> &mut Binary {
            self.put(&v.to_le_bytes(), &v.to_be_bytes())
        }
        fn f64(&mut self, v: f64) -> &mut Binary {
            self.put(&v.to_le_bytes(), &v.to_be_bytes())
        }
        fn u8(&mut self, v: u8) -> &mut Binary {
            self.bytes.push(v);
            self
        }
        fn i32(&mut self, v: i32) -> &mut Binary {
            self.put(&v.to_le_bytes(), &v.to_be_bytes())
        }
        fn u32(&mut self, v: u32) -> &mut Binary {
            self.put(&v.to_le_bytes(), &v.to_be_bytes())
        }
        fn u16(&mut self, v: u16) -> &mut Binary {
            self.put(&v.to_le_bytes(), &v.to_be_bytes())
        }
    }

    /// The research data's layout: float x y z, uchar count + int indices.
    fn research_header(format: &str, vertices: u64, faces: u64) -> String {
        format!(
            "ply\nformat {format} 1.0\ncomment test\nelement vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\nelement face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
        )
    }

    /// A unit square as two triangles, in the research data's binary layout.
    fn square(big: bool) -> Vec<u8> {
        let format = if big {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut b = Binary::new(&research_header(format, 4, 2), big);
        for [x, y] in [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]] {
            b.f32(x).f32(y).f32(0.5);
        }
        b.u8(3).i32(0).i32(1).i32(2);
        b.u8(3).i32(0).i32(2).i32(3);
        b.bytes
    }

    const SQUARE_POSITIONS: [f64; 12] = [0., 0., 0.5, 1., 0., 0.5, 1., 1., 0.5, 0., 1., 0.5];

    #[test]
    fn reads_binary_little_endian() {
        let mesh = read_ply(&square(false)[..]).unwrap();
        assert_eq!(mesh.positions, SQUARE_POSITIONS);
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 2, 3]);
        assert_eq!(mesh.polygons_triangulated, 0);
    }

    #[test]
    fn reads_binary_big_endian() {
        let mesh = read_ply(&square(true)[..]).unwrap();
        assert_eq!(mesh.positions, SQUARE_POSITIONS);
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 2, 3]);
    }

    #[test]
    fn reads_ascii() {
        let text = format!(
            "{}0 0 0.5\n1 0 .5\n1 1 5e-1\n0 1 0.5\n3 0 1 2\n3 0 2 3\n",
            research_header("ascii", 4, 2)
        );
        let mesh = read_ply(text.as_bytes()).unwrap();
        assert_eq!(mesh.positions, SQUARE_POSITIONS);
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 2, 3]);
    }

    #[test]
    fn reads_other_scalar_types_index_types_and_ignores_other_properties_and_elements() {
        // A leading element, extra vertex properties (a list among them), other face
        // properties, `vertex_index`, uint counts and ushort indices, doubles and ints.
        for big in [false, true] {
            let format = if big {
                "binary_big_endian"
            } else {
                "binary_little_endian"
            };
            let header = format!(
                "ply\nformat {format} 1.0\nelement material 2\nproperty uchar shine\n\
                 element vertex 3\nproperty double x\nproperty uchar red\nproperty int y\n\
                 property list uchar float junk\nproperty float z\n\
                 element face 1\nproperty uchar flags\nproperty list uint ushort vertex_index\n\
                 property float quality\nelement edge 1\nproperty int vertex1\nend_header\n"
            );
            let mut b = Binary::new(&header, big);
            b.u8(7).u8(8);
            b.f64(0.125)
                .u8(255)
                .i32(-2)
                .u8(2)
                .f32(1.0)
                .f32(2.0)
                .f32(3.0);
            b.f64(1.0).u8(0).i32(0).u8(0).f32(0.0);
            b.f64(2.0).u8(1).i32(7).u8(1).f32(9.0).f32(-1.5);
            b.u8(1).u32(3).u16(2).u16(0).u16(1).f32(0.5);
            // The `edge` element is missing: nothing after the faces is read.
            let mesh = read_ply(&b.bytes[..]).unwrap();
            assert_eq!(mesh.positions, [0.125, -2., 3., 1., 0., 0., 2., 7., -1.5]);
            assert_eq!(mesh.triangles, [2, 0, 1]);
        }
    }

    #[test]
    fn reads_signed_and_small_index_types() {
        for (list, bytes) in [
            ("char char", vec![3u8, 0, 1, 2]),
            ("uchar uchar", vec![3, 0, 1, 2]),
            ("short short", vec![3, 0, 0, 0, 1, 0, 2, 0]),
            (
                "int uint",
                vec![3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0],
            ),
        ] {
            let header = format!(
                "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty uchar x\nproperty short y\nproperty ushort z\nelement face 1\nproperty list {list} vertex_indices\nend_header\n"
            );
            let mut b = Binary::new(&header, false);
            b.u8(1).put(&[0, 0], &[]).u16(0);
            b.u8(0).put(&[2, 0], &[]).u16(0);
            b.u8(0).put(&[0, 0], &[]).u16(3);
            b.bytes.extend_from_slice(&bytes);
            let mesh = read_ply(&b.bytes[..]).unwrap_or_else(|e| panic!("{list}: {e}"));
            assert_eq!(
                mesh.positions,
                [1., 0., 0., 0., 2., 0., 0., 0., 3.],
                "{list}"
            );
            assert_eq!(mesh.triangles, [0, 1, 2], "{list}");
        }
    }

    #[test]
    fn reads_faces_declared_before_vertices() {
        let text = "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n3 2 1 0\n0 0 0\n1 0 0\n0 1 0\n";
        let mesh = read_ply(text.as_bytes()).unwrap();
        assert_eq!(mesh.triangles, [2, 1, 0]);
        assert_eq!(mesh.positions.len(), 9);
    }

    #[test]
    fn fan_triangulates_polygons() {
        let text = format!(
            "{}0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
            research_header("ascii", 4, 1)
        );
        let mesh = read_ply(text.as_bytes()).unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 2, 3]);
        assert_eq!(mesh.polygons_triangulated, 1);
    }

    #[test]
    fn passes_nan_and_infinity_through_as_values() {
        let text = format!(
            "{}nan 0 0\n1 inf 0\n0 1 -inf\n3 0 1 2\n",
            research_header("ascii", 3, 1)
        );
        let mesh = read_ply(text.as_bytes()).unwrap();
        assert!(mesh.positions[0].is_nan());
        assert_eq!(mesh.positions[4], f64::INFINITY);
        assert_eq!(mesh.positions[8], f64::NEG_INFINITY);

        let mut b = Binary::new(&research_header("binary_little_endian", 3, 1), false);
        b.f32(f32::NAN)
            .f32(0.)
            .f32(0.)
            .f32(1.)
            .f32(f32::INFINITY)
            .f32(0.);
        b.f32(0.).f32(1.).f32(0.).u8(3).i32(0).i32(1).i32(2);
        let mesh = read_ply(&b.bytes[..]).unwrap();
        assert!(mesh.positions[0].is_nan());
        assert_eq!(mesh.positions[4], f64::INFINITY);
    }

    #[test]
    fn refuses_truncated_binary_files() {
        let bytes = square(false);
        // Cut inside vertex 2 (the header, 2 whole vertices and 4 bytes).
        let header_len = research_header("binary_little_endian", 4, 2).len();
        let m = format_message(&bytes[..header_len + 2 * 12 + 4]);
        assert_eq!(
            m,
            "PLY: header declares 4 vertices but the file ends after 2"
        );
        let m = format_message(&bytes[..bytes.len() - 1]);
        assert_eq!(m, "PLY: header declares 2 faces but the file ends after 1");
        let m = format_message(&bytes[..header_len]);
        assert_eq!(
            m,
            "PLY: header declares 4 vertices but the file ends after 0"
        );
    }

    #[test]
    fn refuses_truncated_ascii_files() {
        let header = research_header("ascii", 3, 2);
        let m = format_message(format!("{header}0 0 0\n1 0 0\n").as_bytes());
        assert_eq!(
            m,
            "PLY: header declares 3 vertices but the file ends after 2"
        );
        let m = format_message(format!("{header}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").as_bytes());
        assert_eq!(m, "PLY: header declares 2 faces but the file ends after 1");
        let m = format_message(format!("{header}0 0 0\n1 0\n").as_bytes());
        // The header has 10 lines: the second vertex is on line 12.
        assert_eq!(m, "PLY: line 12: vertex 1: no value for property 'z'");
    }

    #[test]
    fn refuses_non_numeric_tokens() {
        let header = research_header("ascii", 3, 1);
        let m = format_message(format!("{header}0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n").as_bytes());
        assert_eq!(m, "PLY: line 12: vertex 1: 'zero' is not a number");
        let m = format_message(format!("{header}0 0 0\n1 0 0\n0 1 0\n3 0 1.5 2\n").as_bytes());
        assert_eq!(m, "PLY: line 14: face 0: '1.5' is not a vertex index");
        let m = format_message(format!("{header}0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n").as_bytes());
        assert!(m.contains("line 14: face 0: list length 'three'"), "{m}");
        let m = format_message(format!("{header}0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n").as_bytes());
        assert!(
            m.contains("line 14: face 0: 'vertex_indices' declares 4 values but the line has 3"),
            "{m}"
        );
    }

    #[test]
    fn refuses_bad_indices_naming_the_face() {
        let header = research_header("ascii", 3, 2);
        let body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        let m = format_message(format!("{header}{body}3 0 -1 2\n").as_bytes());
        assert_eq!(m, "PLY: face 1: vertex index -1 is negative");
        let m = format_message(format!("{header}{body}3 0 3 2\n").as_bytes());
        assert_eq!(
            m,
            "PLY: face 1: vertex index 3 is out of range (the file has 3 vertices)"
        );
        let m = format_message(format!("{header}{body}2 0 1\n").as_bytes());
        assert_eq!(m, "PLY: face 1 has 2 vertices, at least 3 are needed");

        let mut b = Binary::new(&research_header("binary_big_endian", 3, 1), true);
        for _ in 0..9 {
            b.f32(0.0);
        }
        b.u8(3).i32(0).i32(i32::MIN).i32(2);
        assert_eq!(
            format_message(&b.bytes),
            "PLY: face 0: vertex index -2147483648 is negative"
        );
    }

    #[test]
    fn refuses_a_negative_binary_list_length() {
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list char int vertex_indices\nend_header\n";
        let mut b = Binary::new(header, false);
        for _ in 0..9 {
            b.f32(0.0);
        }
        b.u8(0xff).i32(0);
        let m = format_message(&b.bytes);
        assert!(
            m.starts_with("PLY: face 0: ") && m.contains("negative"),
            "{m}"
        );
    }

    #[test]
    fn refuses_headers_without_what_a_mesh_needs() {
        let no_face = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
        assert!(format_message(no_face.as_bytes()).contains("no 'face' element"));
        let no_vertex = "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n";
        assert!(format_message(no_vertex.as_bytes()).contains("no 'vertex' element"));
        let no_y = research_header("ascii", 1, 0).replace("property float y\n", "");
        assert_eq!(
            format_message(no_y.as_bytes()),
            "PLY: the 'vertex' element has no 'y' property"
        );
        let list_x = research_header("ascii", 1, 0).replace("float x", "list uchar float x");
        assert!(format_message(list_x.as_bytes()).contains("'x' is a list"));
        let no_list = research_header("ascii", 1, 0).replace("vertex_indices", "corners");
        assert!(format_message(no_list.as_bytes()).contains("no 'vertex_indices'"));
        let float_list = research_header("ascii", 1, 0).replace("uchar int", "uchar float");
        assert!(format_message(float_list.as_bytes()).contains("must be a list of integers"));
        let both = research_header("ascii", 1, 0).replace(
            "end_header",
            "property list uchar int vertex_index\nend_header",
        );
        assert!(format_message(both.as_bytes()).contains("both"));
        let scalar = research_header("ascii", 1, 0).replace("list uchar int", "int");
        assert!(format_message(scalar.as_bytes()).contains("must be a list of integers"));
    }

    #[test]
    fn refuses_malformed_headers() {
        let m = format_message(b"OFF\n3 1 0\n");
        assert!(m.starts_with("PLY: header: "), "{m}");
        assert!(format_message(b"").starts_with("PLY: header: "));
        let m = format_message(
            research_header("ascii", 1, 0)
                .replace("end_header\n", "")
                .as_bytes(),
        );
        assert!(m.contains("end_header"), "{m}");
        let m = format_message(
            research_header("ascii", 1, 0)
                .replace("float y", "float128 y")
                .as_bytes(),
        );
        assert!(m.starts_with("PLY: header: Line 6"), "{m}");
        assert!(!m.contains('\n'), "{m}");
    }

    #[test]
    fn absurd_counts_fail_without_allocating_them() {
        // More vertices than u32 indices address: refused from the header alone.
        let m = format_message(
            research_header("binary_little_endian", 1_000_000_000_000_000, 1).as_bytes(),
        );
        assert!(
            m.contains("1000000000000000 vertices, more than 32-bit"),
            "{m}"
        );
        // A count that fits: the read runs out of data after the one vertex there is.
        for format in ["binary_little_endian", "ascii"] {
            let mut bytes = research_header(format, 4_000_000_000, 1).into_bytes();
            bytes.extend_from_slice(if format == "ascii" {
                &b"0 0 0\n"[..]
            } else {
                &[0; 12][..]
            });
            let m = format_message(&bytes);
            assert_eq!(
                m,
                "PLY: header declares 4000000000 vertices but the file ends after 1"
            );
        }
        let mut b = Binary::new(&research_header("binary_little_endian", 3, 1 << 60), false);
        for _ in 0..9 {
            b.f32(0.0);
        }
        let m = format_message(&b.bytes);
        assert_eq!(
            m,
            format!(
                "PLY: header declares {} faces but the file ends after 0",
                1u64 << 60
            )
        );
    }

    #[test]
    fn an_ascii_list_length_must_fit_its_count_type() {
        let mut text = research_header("ascii", 3, 1);
        text += "0 0 0\n1 0 0\n0 1 0\n300";
        for _ in 0..300 {
            text += " 0";
        }
        text += "\n";
        assert_eq!(
            format_message(text.as_bytes()),
            "PLY: line 14: face 0: list length 300 of 'vertex_indices' does not fit its \
             declared count type uchar (at most 255)"
        );
        // 255 fits (and is then read as the polygon it is).
        let text = text.replacen("\n300 0", "\n255", 1);
        let mesh = read_ply(text.as_bytes()).unwrap();
        assert_eq!(mesh.triangles.len(), 3 * 253);
    }

    #[test]
    fn the_header_read_is_bounded() {
        let mut bytes = b"ply\nformat ascii 1.0\ncomment ".to_vec();
        bytes.extend(std::iter::repeat_n(b'x', MAX_PLY_HEADER_BYTES));
        let m = format_message(&bytes);
        assert_eq!(
            m,
            "PLY: header: no 'end_header' within 262144 bytes (is this a PLY file?)"
        );
        // An endless header line too.
        let endless = std::io::BufReader::new(std::io::repeat(0));
        assert!(matches!(read_ply(endless), Err(Error::Format(_))));
    }

    #[test]
    fn a_known_file_size_must_hold_the_declared_counts() {
        let bytes = square(false);
        let payload = (bytes.len() - research_header("binary_little_endian", 4, 2).len()) as u64;
        // 4 vertices of 12 bytes, 2 faces of 1 + 3 x 4 at least: exactly the payload.
        assert_eq!(payload, 4 * 12 + 2 * 13);
        assert!(read_ply_sized(&bytes[..], Some(bytes.len() as u64)).is_ok());
        let err = read_ply_sized(&bytes[..], Some(bytes.len() as u64 - 1)).unwrap_err();
        assert!(
            matches!(&err, Error::Format(m) if m == "PLY: header declares 4 vertices and 2 faces, at least 74 bytes of data, but the file has 73 bytes after the header"),
            "{err:?}"
        );
        // ASCII: two bytes a value at least; an element after vertex and face is not read.
        let text = format!(
            "{}0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            research_header("ascii", 3, 1).replace(
                "end_header",
                "element junk 99999\nproperty int a\nend_header"
            )
        );
        assert!(read_ply_sized(text.as_bytes(), Some(text.len() as u64)).is_ok());
        let huge = text.replacen("vertex 3", "vertex 3000000", 1);
        let err = read_ply_sized(huge.as_bytes(), Some(huge.len() as u64)).unwrap_err();
        assert!(
            matches!(&err, Error::Format(m) if m.contains("at least 18000008 bytes")),
            "{err:?}"
        );
    }

    #[test]
    fn elements_without_properties_take_no_time() {
        let header = research_header("binary_little_endian", 4, 2).replace(
            "element vertex",
            "element nothing 1000000000000000\nelement vertex",
        );
        let mut bytes = header.into_bytes();
        bytes.extend_from_slice(
            &square(false)[research_header("binary_little_endian", 4, 2).len()..],
        );
        let mesh = read_ply(&bytes[..]).unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 2, 3]);
    }

    #[test]
    fn unused_elements_are_checked_for_truncation_too() {
        let header = "ply\nformat ascii 1.0\nelement junk 3\nproperty int a\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n1\n";
        assert_eq!(
            format_message(header.as_bytes()),
            "PLY: header declares 3 'junk' elements but the file ends after 1"
        );
    }

    /// The project's research data, read where it lies (never copied): the counts must
    /// match `index.csv`. Skipped where the data folder is absent.
    #[test]
    fn reads_the_research_data() {
        let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
        let index = match std::fs::read_to_string(data.join("index.csv")) {
            Ok(index) => index,
            Err(_) => {
                println!("skipped: no research data at {}", data.display());
                return;
            }
        };
        // One shape of each set; SCAPE's meshes are non-manifold and must load as they are.
        for (set, shape) in [
            ("tosca", "cat0"),
            ("scape", "mesh000"),
            ("faust_r", "tr_reg_000"),
        ] {
            let row = index
                .lines()
                .find(|l| l.starts_with(&format!("{set},{shape},")))
                .unwrap_or_else(|| panic!("{set}/{shape} is not in index.csv"));
            let fields: Vec<&str> = row.split(',').collect();
            let vertices: usize = fields[3].parse().unwrap();
            let faces: usize = fields[4].parse().unwrap();
            let path = data.join(set).join("meshes").join(format!("{shape}.ply"));
            let mesh = crate::mesh::io::read_mesh(&path).unwrap();
            assert_eq!(mesh.positions.len(), 3 * vertices, "{set}/{shape}");
            assert_eq!(mesh.triangles.len(), 3 * faces, "{set}/{shape}");
            assert_eq!(mesh.polygons_triangulated, 0);
            assert!(mesh.positions.iter().all(|x| x.is_finite()));
        }
    }
}
