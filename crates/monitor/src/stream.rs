//! The monitor on a byte stream (`rampguard monitor`): newline-delimited JSON in, JSON lines
//! out, each written and flushed as soon as it is decided:
//!
//! - a [`crate::DecisionLine`] per decision change (alarm raised or cleared, most likely
//!   hypothesis, start, reset), or per sample with `every`;
//! - an [`crate::ErrorLine`] per refused line (its number, the field at fault), after which the
//!   monitor goes on; a record kept aside off the feed's clock gets its error line when a later
//!   line decides it (with its own line number);
//! - at the end of the input (or when a header stops it), one [`crate::EndLine`] of counts.
//!
//! A line longer than [`MAX_LINE_BYTES`] or not UTF-8 is refused without being parsed.

use std::io::{self, BufRead, Write};

use crate::engine::Monitor;
use crate::lines::ErrorLine;
use crate::record::{Refusal, RefusalKind};

/// Why a stream stopped early: its input could not be read, or its output not written (a
/// closed pipe, a full disk); the two have different exit codes.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// Reading the input failed.
    #[error("cannot read the feed: {0}")]
    Read(io::Error),
    /// Writing the output failed.
    #[error("cannot write the decisions: {0}")]
    Write(io::Error),
}

/// Longest line read \[bytes\]; a longer one is refused (`too_long`) and skipped.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// What one read gave.
enum Read {
    /// A line is in the buffer.
    Line,
    /// A line longer than the limit was skipped (its length in bytes).
    TooLong(usize),
    /// End of input.
    End,
}

/// Reads one line (without its `\n` and a trailing `\r`) into `buf`, at most `max` bytes;
/// the rest of a longer line is skipped.
fn read_line(input: &mut impl BufRead, buf: &mut Vec<u8>, max: usize) -> io::Result<Read> {
    buf.clear();
    let mut len = 0usize;
    let mut any = false;
    loop {
        let chunk = match input.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            break;
        }
        any = true;
        let (take, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i, true),
            None => (chunk.len(), false),
        };
        if len + take <= max {
            buf.extend_from_slice(&chunk[..take]);
        }
        len += take;
        input.consume(take + usize::from(done));
        if done {
            break;
        }
    }
    if !any {
        return Ok(Read::End);
    }
    if len > max {
        buf.clear();
        return Ok(Read::TooLong(len));
    }
    if buf.last() == Some(&b'\r') {
        buf.pop();
    }
    Ok(Read::Line)
}

fn write_json(out: &mut impl Write, value: &impl serde::Serialize) -> io::Result<()> {
    serde_json::to_writer(&mut *out, value).map_err(io::Error::other)?;
    out.write_all(b"\n")?;
    out.flush()
}

/// Runs `monitor` over `input`, writing to `out`: decision lines on change (every sample with
/// `every`), error lines, and the end line. Returns true when the input was read to its end,
/// false when a header stopped the monitor. Only reading or writing can fail.
pub fn run(
    monitor: &mut Monitor,
    mut input: impl BufRead,
    out: &mut impl Write,
    every: bool,
) -> Result<bool, StreamError> {
    let w = StreamError::Write;
    let mut buf = Vec::with_capacity(256);
    let mut line = 0u64;
    loop {
        let read = read_line(&mut input, &mut buf, MAX_LINE_BYTES).map_err(StreamError::Read)?;
        line += 1;
        let result = match read {
            Read::End => break,
            Read::TooLong(n) => Err(monitor.refuse(Refusal {
                kind: RefusalKind::TooLong,
                field: None,
                message: format!("line of {n} bytes exceeds {MAX_LINE_BYTES} bytes (skipped)"),
            })),
            Read::Line => match std::str::from_utf8(&buf) {
                Ok(text) => monitor.push_line(line, text),
                Err(e) => Err(monitor.refuse(Refusal {
                    kind: RefusalKind::Json,
                    field: None,
                    message: format!("not UTF-8 text: {e}"),
                })),
            },
        };
        for (l, r) in monitor.take_late_refusals() {
            write_json(out, &ErrorLine::of(&r, l)).map_err(w)?;
        }
        match result {
            Ok(decisions) => {
                for d in decisions.iter().filter(|d| every || d.event.is_change()) {
                    write_json(out, d).map_err(w)?;
                    monitor.count_written();
                }
            }
            Err(r) => write_json(out, &ErrorLine::of(&r, line)).map_err(w)?,
        }
        if monitor.stopped() {
            break;
        }
    }
    monitor.finish();
    for (l, r) in monitor.take_late_refusals() {
        write_json(out, &ErrorLine::of(&r, l)).map_err(w)?;
    }
    write_json(out, monitor.counts()).map_err(w)?;
    Ok(!monitor.stopped())
}
