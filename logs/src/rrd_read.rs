//! Reading `.rrd` files back, in one pass: every recording's temporal data as columns.
//!
//! **Framing first.** The file is walked by rerun 0.36's framing (a 12-byte header starting `RRF2`, then
//! messages of a 16-byte header, kind and length as u64 LE, and `length` bytes) up to its last whole message
//! or its `End` message, so a file cut short (a crash, a full disk) is read up to its cut and its flushed
//! episodes come back whole.
//!
//! **Then rerun's decoder** (`re_log_encoding`, the one the viewer uses) decodes those messages into chunks;
//! blueprint stores and static chunks are left out. A damaged message is an [`Error::Unreadable`] naming the
//! file, and so is a panic inside the decoder (caught here). One failure is not caught: a damaged length field
//! inside a message can make the arrow decoder ask for petabytes, and a failed allocation aborts the process.
//! `quadgym.logs.read_rrd` therefore reads in a child process by default.
//!
//! **Columns.** Per recording and entity: the `step` timeline, `sim_time` in seconds, other timelines as raw
//! integers, and each numeric component (`Scalars:scalars`, `Transform3D:translation`, ...) as a [`Column`]:
//! rows of one shape become one dense `f64` array, rows of different shapes (the trails) a nested list. Chunks
//! of one entity are ordered by their first `step`.

use std::collections::BTreeMap;
use std::io::{BufReader, Read};
use std::path::Path;

use rerun::external::arrow::array::{
    Array, ArrayRef, AsArray, FixedSizeListArray, GenericListArray, OffsetSizeTrait,
};
use rerun::external::arrow::datatypes::{
    DataType, Float16Type, Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type,
    UInt8Type, UInt16Type, UInt32Type, UInt64Type,
};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

use crate::error::{Error, Result};

/// One value of a component column that is not dense.
#[derive(Clone, Debug, PartialEq)]
pub enum Nested {
    /// A number (integers and booleans as `f64`).
    Number(f64),
    /// A string.
    Text(String),
    /// A list (a row, a strip, a point).
    List(Vec<Nested>),
}

/// A component's rows.
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// Every row has the same shape: `shape[0]` rows, values in row-major order.
    Dense {
        /// Rows first, then each row's shape.
        shape: Vec<usize>,
        /// The values.
        values: Vec<f64>,
    },
    /// Rows of different shapes, one [`Nested::List`] each.
    Ragged(Vec<Nested>),
}

/// One entity's temporal data in a recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EntityColumns {
    /// Timelines: `step` and the others as raw integers (`sim_time` in nanoseconds).
    pub timelines: BTreeMap<String, Vec<i64>>,
    /// Components by name (`Scalars:scalars`).
    pub components: BTreeMap<String, Column>,
}

/// Every recording of a file, in the order they first appear: `(recording id, entity path → columns)`.
pub type RrdContents = Vec<(String, BTreeMap<String, EntityColumns>)>;

const FILE_HEADER_BYTES: usize = 12;
const MESSAGE_HEADER_BYTES: usize = 16;
/// The message kinds of rerun 0.36 (`End`, `SetStoreInfo`, `ArrowMsg`, `BlueprintActivationCommand`).
const END: u64 = 0;
const LAST_KIND: u64 = 3;

fn unreadable(path: &Path, message: impl Into<String>) -> Error {
    Error::Unreadable {
        path: path.display().to_string(),
        message: message.into(),
    }
}

/// The length of the file's readable prefix: up to and with its `End` message, or up to its last whole
/// message when it was cut short.
fn readable_prefix(path: &Path, data: &[u8]) -> Result<usize> {
    // A file cut inside its header (a writer killed at once) holds nothing yet.
    if data.len() < FILE_HEADER_BYTES && b"RRF2".starts_with(&data[..data.len().min(4)]) {
        return Ok(0);
    }
    if data.len() < FILE_HEADER_BYTES || &data[..4] != b"RRF2" {
        return Err(unreadable(
            path,
            "not an .rrd file of rerun 0.36 (no `RRF2` header)",
        ));
    }
    let word = |at: usize| {
        let mut bytes = [0_u8; 8];
        bytes.copy_from_slice(&data[at..at + 8]);
        u64::from_le_bytes(bytes)
    };
    let mut at = FILE_HEADER_BYTES;
    while at + MESSAGE_HEADER_BYTES <= data.len() {
        let kind = word(at);
        let Some(end) = usize::try_from(word(at + 8))
            .ok()
            .and_then(|len| (at + MESSAGE_HEADER_BYTES).checked_add(len))
            .filter(|&end| end <= data.len())
        else {
            break;
        };
        if kind > LAST_KIND {
            return Err(unreadable(
                path,
                format!("unknown message kind {kind} at byte {at}"),
            ));
        }
        at = end;
        if kind == END {
            break;
        }
    }
    Ok(at)
}

/// Reads every recording's temporal data.
///
/// # Errors
/// [`Error::Unreadable`] naming the file when it cannot be read, is not an `.rrd` file, or holds a damaged
/// message (the decoder's message, or its panic's).
pub fn read_rrd(path: &Path) -> Result<RrdContents> {
    // No panic leaves this function: one inside rerun's decoder (or ours) becomes an `Unreadable` error.
    std::panic::catch_unwind(|| {
        let mut data = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut data))
            .map_err(|e| unreadable(path, e.to_string()))?;
        let prefix = readable_prefix(path, &data)?;
        decode(path, &data[..prefix])
    })
    .unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| panic.downcast_ref::<&str>().copied())
            .unwrap_or("no message");
        Err(unreadable(
            path,
            format!("damaged: rerun's decoder panicked ({what})"),
        ))
    })
}

fn decode(path: &Path, data: &[u8]) -> Result<RrdContents> {
    if data.is_empty() {
        return Ok(Vec::new());
    }
    let mut order: Vec<String> = Vec::new();
    let mut chunks: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
    for msg in DecoderApp::decode_lazy(BufReader::new(data)) {
        let msg = msg.map_err(|e| unreadable(path, format!("damaged: {e}")))?;
        let LogMsg::ArrowMsg(store_id, arrow_msg) = msg else {
            continue;
        };
        if !store_id.is_recording() {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow_msg)
            .map_err(|e| unreadable(path, format!("damaged: {e}")))?;
        let id = store_id.recording_id().to_string();
        if !chunks.contains_key(&id) {
            order.push(id.clone());
        }
        let list = chunks.entry(id).or_default();
        if !chunk.is_static() && chunk.num_rows() > 0 {
            list.push(chunk);
        }
    }
    order
        .into_iter()
        .map(|id| {
            let mut list = chunks.remove(&id).unwrap_or_default();
            let first_step = |c: &Chunk| {
                c.timelines()
                    .iter()
                    .find(|(name, _)| name.as_str() == "step")
                    .and_then(|(_, t)| t.times_raw().first().copied())
                    .unwrap_or(0)
            };
            list.sort_by_key(first_step);
            let mut entities: BTreeMap<String, Vec<Chunk>> = BTreeMap::new();
            for chunk in list {
                entities
                    .entry(chunk.entity_path().to_string())
                    .or_default()
                    .push(chunk);
            }
            let entities = entities
                .into_iter()
                .map(|(entity, chunks)| (entity, entity_columns(&chunks)))
                .collect();
            Ok((id, entities))
        })
        .collect()
}

/// One entity's chunks (in order) as columns; a component missing from a chunk is left out of that chunk's
/// rows, as a timeline is.
fn entity_columns(chunks: &[Chunk]) -> EntityColumns {
    let mut out = EntityColumns::default();
    let mut rows: BTreeMap<String, Vec<Nested>> = BTreeMap::new();
    for chunk in chunks {
        for (name, column) in chunk.timelines() {
            out.timelines
                .entry(name.as_str().to_owned())
                .or_default()
                .extend_from_slice(column.times_raw());
        }
        for column in chunk.components().values() {
            let name = column.descriptor.display_name();
            if name.starts_with("rerun.") {
                continue;
            }
            let Some(values) = list_rows(&column.list_array) else {
                // A component of a type without a numeric reading (structs, unions, binary): left out.
                continue;
            };
            rows.entry(name.to_owned()).or_default().extend(values);
        }
    }
    out.components = rows
        .into_iter()
        .map(|(name, rows)| (name, densify(rows)))
        .collect();
    out
}

fn list_rows<O: OffsetSizeTrait>(a: &GenericListArray<O>) -> Option<Vec<Nested>> {
    (0..a.len())
        .map(|i| {
            if a.is_null(i) {
                Some(Nested::List(Vec::new()))
            } else {
                nested(&a.value(i))
            }
        })
        .collect()
}

fn fixed_rows(a: &FixedSizeListArray) -> Option<Vec<Nested>> {
    (0..a.len()).map(|i| nested(&a.value(i))).collect()
}

/// An arrow array as a list of its elements, or `None` for a type without a numeric reading.
fn nested(array: &ArrayRef) -> Option<Nested> {
    macro_rules! numbers {
        ($t:ty) => {
            array
                .as_primitive::<$t>()
                .iter()
                .map(|v| Nested::Number(v.map_or(f64::NAN, |v| f64::from(v))))
                .collect()
        };
    }
    // 64-bit integers as f64, as numpy's float conversion does.
    #[allow(clippy::cast_precision_loss)]
    let items: Vec<Nested> = match array.data_type() {
        DataType::Float16 => array
            .as_primitive::<Float16Type>()
            .iter()
            .map(|v| Nested::Number(v.map_or(f64::NAN, f64::from)))
            .collect(),
        DataType::Float32 => numbers!(Float32Type),
        DataType::Float64 => numbers!(Float64Type),
        DataType::Int8 => numbers!(Int8Type),
        DataType::Int16 => numbers!(Int16Type),
        DataType::Int32 => numbers!(Int32Type),
        DataType::UInt8 => numbers!(UInt8Type),
        DataType::UInt16 => numbers!(UInt16Type),
        DataType::UInt32 => numbers!(UInt32Type),
        DataType::Int64 => array
            .as_primitive::<Int64Type>()
            .iter()
            .map(|v| Nested::Number(v.map_or(f64::NAN, |v| v as f64)))
            .collect(),
        DataType::UInt64 => array
            .as_primitive::<UInt64Type>()
            .iter()
            .map(|v| Nested::Number(v.map_or(f64::NAN, |v| v as f64)))
            .collect(),
        DataType::Boolean => array
            .as_boolean()
            .iter()
            .map(|v| Nested::Number(v.map_or(f64::NAN, |b| f64::from(u8::from(b)))))
            .collect(),
        DataType::Utf8 => array
            .as_string::<i32>()
            .iter()
            .map(|v| Nested::Text(v.unwrap_or_default().to_owned()))
            .collect(),
        DataType::LargeUtf8 => array
            .as_string::<i64>()
            .iter()
            .map(|v| Nested::Text(v.unwrap_or_default().to_owned()))
            .collect(),
        DataType::List(_) => list_rows(array.as_list::<i32>())?,
        DataType::LargeList(_) => list_rows(array.as_list::<i64>())?,
        DataType::FixedSizeList(..) => fixed_rows(array.as_fixed_size_list())?,
        _ => return None,
    };
    Some(Nested::List(items))
}

/// The shape of a value if it is a (nested) list of numbers of one shape.
fn shape_of(value: &Nested) -> Option<Vec<usize>> {
    match value {
        Nested::Number(_) => Some(Vec::new()),
        Nested::Text(_) => None,
        Nested::List(items) => {
            let mut shape = vec![items.len()];
            if let Some(first) = items.first() {
                let inner = shape_of(first)?;
                if items[1..]
                    .iter()
                    .any(|v| shape_of(v).as_ref() != Some(&inner))
                {
                    return None;
                }
                shape.extend(inner);
            }
            Some(shape)
        }
    }
}

fn flatten_into(value: &Nested, out: &mut Vec<f64>) {
    match value {
        Nested::Number(v) => out.push(*v),
        Nested::Text(_) => {}
        Nested::List(items) => items.iter().for_each(|v| flatten_into(v, out)),
    }
}

/// Rows of one shape as one dense array; the rest stay nested.
fn densify(rows: Vec<Nested>) -> Column {
    let all = Nested::List(rows);
    match shape_of(&all) {
        Some(shape) => {
            let mut values = Vec::with_capacity(shape.iter().product());
            flatten_into(&all, &mut values);
            Column::Dense { shape, values }
        }
        None => match all {
            Nested::List(rows) => Column::Ragged(rows),
            other => Column::Ragged(vec![other]),
        },
    }
}
