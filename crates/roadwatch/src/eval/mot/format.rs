//! The MOTChallenge text format: one `frame,id,x,y,w,h,conf,-1,-1,-1` box per line ([`parse_mot`],
//! [`format_mot`]; see [`crate::eval::mot`]'s module documentation).

use crate::object::BBox;
use crate::records::ObjectRecord;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use thiserror::Error;

/// One box of one frame in MOTChallenge terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotBox {
    /// Frame number, 1-based as in MOTChallenge files (roadwatch frame index + 1).
    pub frame: u64,
    /// Track (identity) id.
    pub id: u64,
    /// Left edge, pixels.
    pub x: f64,
    /// Top edge, pixels.
    pub y: f64,
    /// Width, pixels (>= 0).
    pub w: f64,
    /// Height, pixels (>= 0).
    pub h: f64,
    /// Confidence for predictions; in ground truth 0 means "not scored" and anything else "scored".
    pub conf: f64,
}

impl MotBox {
    /// A box for roadwatch frame index `frame_index` (0-based; stored as `frame_index + 1`).
    pub fn from_bbox(frame_index: u64, id: u64, bbox: &BBox) -> MotBox {
        MotBox {
            frame: frame_index + 1,
            id,
            x: f64::from(bbox.x),
            y: f64::from(bbox.y),
            w: f64::from(bbox.width),
            h: f64::from(bbox.height),
            conf: 1.0,
        }
    }

    /// The box of a pipeline object of roadwatch frame index `frame_index` (0-based), with its
    /// track id as identity and confidence 1.
    pub fn from_record(frame_index: u64, record: &ObjectRecord) -> MotBox {
        MotBox::from_bbox(frame_index, record.track_id, &record.bbox)
    }

    /// Intersection over union with another box, 0..=1 (0 when the union is empty).
    pub fn iou(&self, other: &MotBox) -> f64 {
        let ix = (self.x + self.w).min(other.x + other.w) - self.x.max(other.x);
        let iy = (self.y + self.h).min(other.y + other.h) - self.y.max(other.y);
        if !(ix > 0.0 && iy > 0.0) {
            return 0.0;
        }
        let inter = ix * iy;
        let union = self.w * self.h + other.w * other.h - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }
}

/// A line of a MOTChallenge file could not be read. Line numbers are 1-based.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MotParseError {
    /// Fewer than the six required fields `frame,id,x,y,w,h`.
    #[error(
        "line {line}: expected at least 6 comma-separated fields (frame,id,x,y,w,h), found {found}"
    )]
    TooFewFields {
        /// Line number.
        line: usize,
        /// Number of fields found.
        found: usize,
    },
    /// A field is not a number.
    #[error("line {line}: field `{field}` is not a number: {text:?}")]
    NotANumber {
        /// Line number.
        line: usize,
        /// Field name (`frame`, `id`, `x`, ...).
        field: &'static str,
        /// The text found.
        text: String,
    },
    /// A field is a number but not an allowed one.
    #[error("line {line}: field `{field}`: {message}")]
    Invalid {
        /// Line number.
        line: usize,
        /// Field name.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The same id appears twice in one frame.
    #[error("line {line}: id {id} appears twice in frame {frame} (first on line {first_line})")]
    DuplicateId {
        /// Line number of the second occurrence.
        line: usize,
        /// Line number of the first occurrence.
        first_line: usize,
        /// Frame number.
        frame: u64,
        /// The repeated id.
        id: u64,
    },
}

fn parse_f64(line: usize, field: &'static str, text: &str) -> Result<f64, MotParseError> {
    let value: f64 = text.parse().map_err(|_| MotParseError::NotANumber {
        line,
        field,
        text: text.to_string(),
    })?;
    if !value.is_finite() {
        return Err(MotParseError::Invalid {
            line,
            field,
            message: format!("{text} is not finite"),
        });
    }
    Ok(value)
}

/// A whole number written as an integer or as a float with no fractional part (`"3"`, `"3.0"`).
fn parse_whole(
    line: usize,
    field: &'static str,
    text: &str,
    min: u64,
) -> Result<u64, MotParseError> {
    let value = match text.parse::<u64>() {
        Ok(v) => v as f64,
        Err(_) => parse_f64(line, field, text)?,
    };
    if value.fract() != 0.0 || value < min as f64 || value > 9.0e15 {
        return Err(MotParseError::Invalid {
            line,
            field,
            message: format!("{text} is not a whole number >= {min}"),
        });
    }
    Ok(value as u64)
}

/// Reads MOTChallenge text: one `frame,id,x,y,w,h[,conf[,...]]` box per line (fields may carry
/// spaces around them; blank lines are skipped). `conf` defaults to 1 when absent. Frames must be
/// `>= 1`, ids `>= 0` (detections without identity, id `-1`, cannot be scored for tracking), sizes
/// `>= 0`, and an id may appear once per frame. Boxes are returned in file order.
pub fn parse_mot(text: &str) -> Result<Vec<MotBox>, MotParseError> {
    let mut boxes = Vec::new();
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let fields: Vec<&str> = raw.split(',').map(str::trim).collect();
        if fields.len() < 6 {
            return Err(MotParseError::TooFewFields {
                line,
                found: fields.len(),
            });
        }
        let frame = parse_whole(line, "frame", fields[0], 1)?;
        let id = parse_whole(line, "id", fields[1], 0)?;
        let x = parse_f64(line, "x", fields[2])?;
        let y = parse_f64(line, "y", fields[3])?;
        let w = parse_f64(line, "w", fields[4])?;
        let h = parse_f64(line, "h", fields[5])?;
        for (field, v) in [("w", w), ("h", h)] {
            if v < 0.0 {
                return Err(MotParseError::Invalid {
                    line,
                    field,
                    message: format!("{v} is negative"),
                });
            }
        }
        let conf = match fields.get(6) {
            Some(t) => parse_f64(line, "conf", t)?,
            None => 1.0,
        };
        if let Some(&first_line) = seen.get(&(frame, id)) {
            return Err(MotParseError::DuplicateId {
                line,
                first_line,
                frame,
                id,
            });
        }
        seen.insert((frame, id), line);
        boxes.push(MotBox {
            frame,
            id,
            x,
            y,
            w,
            h,
            conf,
        });
    }
    Ok(boxes)
}

/// Writes boxes as MOTChallenge text, one `frame,id,x,y,w,h,conf,-1,-1,-1` line each (in the given
/// order, each line ending in `\n`). Numbers use Rust's shortest round-trip form, so
/// `parse_mot(&format_mot(b)) == b` for boxes that [`parse_mot`] accepts.
pub fn format_mot(boxes: &[MotBox]) -> String {
    use std::fmt::Write;
    let mut out = String::with_capacity(boxes.len() * 40);
    for b in boxes {
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},-1,-1,-1",
            b.frame, b.id, b.x, b.y, b.w, b.h, b.conf
        );
    }
    out
}
