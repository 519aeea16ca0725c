//! GPU buffers that grow on demand, keeping their contents, so that an overflowing pass can
//! simply be run again.

use super::Context;
use crate::error::{Result, SvoError};
use wgpu::BufferUsages as U;

/// A set of parallel storage buffers holding `cap` entries each (entry width per buffer).
pub struct Growable {
    label: &'static str,
    widths: &'static [u64],
    pub cap: u32,
    pub bufs: Vec<wgpu::Buffer>,
}

impl Growable {
    pub const fn new(label: &'static str, widths: &'static [u64]) -> Growable {
        Growable {
            label,
            widths,
            cap: 0,
            bufs: Vec::new(),
        }
    }

    /// Most entries one binding of the widest buffer holds.
    pub fn max_entries(&self, ctx: &Context) -> u32 {
        let binding = ctx.max_binding();
        let widest = self.widths.iter().copied().max().unwrap_or(4);
        (binding / widest).min(i32::MAX as u64) as u32
    }

    /// Holds at least `need` entries. When it must (re)allocate it takes at least `hint` (the
    /// expected total) and at least double, so repeated growth stays rare; old contents are kept.
    pub fn ensure(&mut self, ctx: &Context, need: u32, hint: u32) -> Result<()> {
        if need <= self.cap && !self.bufs.is_empty() {
            return Ok(());
        }
        let max = self.max_entries(ctx);
        if need > max {
            return Err(SvoError::OutOfMemory(format!(
                "the {} needs {need} entries, more than this device binds at once ({max}): lower the resolution",
                self.label
            )));
        }
        let cap = grown_capacity(need, self.cap, hint, max);
        let bufs: Vec<wgpu::Buffer> = self
            .widths
            .iter()
            .map(|w| ctx.buffer(self.label, cap as u64 * w, U::STORAGE | U::COPY_SRC | U::COPY_DST))
            .collect::<Result<_>>()?;
        if !self.bufs.is_empty() {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            for (old, new) in self.bufs.iter().zip(&bufs) {
                enc.copy_buffer_to_buffer(old, 0, new, 0, old.size());
            }
            ctx.queue.submit([enc.finish()]);
        }
        self.cap = cap;
        self.bufs = bufs;
        Ok(())
    }
}

/// The capacity a pool of `cap` grows to when it must hold `need` entries: a quarter more than
/// needed, at least double the old and at least `hint` (the expected total), so repeated growth
/// stays rare; at most `max`.
pub fn grown_capacity(need: u32, cap: u32, hint: u32, max: u32) -> u32 {
    (need as u64 * 5 / 4)
        .max(cap as u64 * 2)
        .max(hint as u64)
        .clamp(1, max as u64) as u32
}
