//! What the device holds of a buffer the CPU writes, kept on the CPU, so
//! that a frame sends only what changed since the device last had it.
//!
//! A settled tank's particles come back from the device each frame and go
//! back unchanged; a spawn appends; the guard parks one particle. Each is a
//! write of what differs, not of every particle. The device's buffer ends
//! bit for bit as a whole write would leave it: blocks are compared as
//! bytes (a -0.0 is not a 0.0, a NaN is not equal to itself only as a
//! float).

use std::ops::Range;

/// Bytes compared, and written, as one: large enough that a scattered
/// change costs a few writes, small enough that one changed particle does
/// not send the whole buffer.
const BLOCK: usize = 4096;

/// A device buffer's content as the device holds it.
#[derive(Debug, Default)]
pub(crate) struct Mirror {
    held: Vec<u8>,
    /// The byte ranges of the last write that differed.
    runs: Vec<Range<usize>>,
}

impl Mirror {
    /// The device's buffer is new (or its content unknown): the next write
    /// sends everything.
    pub(crate) fn forget(&mut self) {
        self.held.clear();
    }

    /// The device's buffer holds `data` at its start (as read back).
    pub(crate) fn hold(&mut self, data: &[u8]) {
        self.held.clear();
        self.held.extend_from_slice(data);
    }

    /// Makes the buffer's start hold `data`: `send(offset, bytes)` for each
    /// run of blocks that differ from what it holds (in order, none when
    /// nothing changed). Lengths are whole 4-byte words, as wgpu's writes
    /// want them.
    pub(crate) fn write(&mut self, data: &[u8], mut send: impl FnMut(u64, &[u8])) {
        debug_assert_eq!(data.len() % 4, 0, "whole words");
        self.runs.clear();
        let mut start = None;
        for (k, block) in data.chunks(BLOCK).enumerate() {
            let at = k * BLOCK;
            let same = self.held.get(at..at + block.len()) == Some(block);
            match (same, start) {
                (false, None) => start = Some(at),
                (true, Some(s)) => {
                    self.runs.push(s..at);
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            self.runs.push(s..data.len());
        }
        self.held.resize(data.len(), 0);
        for run in &self.runs {
            self.held[run.clone()].copy_from_slice(&data[run.clone()]);
            send(run.start as u64, &data[run.clone()]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The writes `data` gives after `mirror`'s earlier ones.
    fn writes(mirror: &mut Mirror, data: &[f32]) -> Vec<(u64, usize)> {
        let mut out = Vec::new();
        mirror.write(bytemuck::cast_slice(data), |at, bytes| {
            out.push((at, bytes.len()))
        });
        out
    }

    #[test]
    fn only_what_changed_is_sent() {
        let n = 5000; // 20,000 bytes: four whole blocks and a part
        let mut data: Vec<f32> = (0..n).map(|k| k as f32).collect();
        let mut m = Mirror::default();
        assert_eq!(writes(&mut m, &data), [(0, 4 * n)], "all, the first time");
        assert_eq!(writes(&mut m, &data), [], "nothing when nothing changed");
        data[1500] = -1.0;
        assert_eq!(writes(&mut m, &data), [(4096, 4096)], "one block");
        data[10] = 0.5;
        data[4999] = 0.5;
        assert_eq!(
            writes(&mut m, &data),
            [(0, 4096), (16384, 4 * n - 16384)],
            "two runs"
        );
        data.extend([7.0; 100]);
        assert_eq!(
            writes(&mut m, &data),
            [(16384, 4 * n + 400 - 16384)],
            "the appended tail"
        );
        data.truncate(1000);
        assert_eq!(
            writes(&mut m, &data),
            [],
            "a shorter buffer holds its start"
        );
        data.resize(2000, 3.0);
        assert_eq!(
            writes(&mut m, &data),
            [(0, 8000)],
            "what grows back is sent"
        );
        m.forget();
        assert_eq!(writes(&mut m, &data), [(0, 8000)], "all, once forgotten");
    }

    #[test]
    fn bits_are_compared_not_values() {
        let mut m = Mirror::default();
        writes(&mut m, &[0.0, f32::NAN]);
        assert_eq!(writes(&mut m, &[-0.0, f32::NAN]), [(0, 8)], "-0 is not 0");
        assert_eq!(
            writes(&mut m, &[-0.0, f32::NAN]),
            [],
            "the same NaN is the same bits"
        );
    }

    #[test]
    fn held_data_is_what_the_device_has() {
        let mut m = Mirror::default();
        let read_back = [1.0f32, 2.0, 3.0];
        m.hold(bytemuck::cast_slice(&read_back));
        assert_eq!(writes(&mut m, &read_back), []);
        assert_eq!(writes(&mut m, &[1.0, 2.0, 4.0]), [(0, 12)]);
    }
}
