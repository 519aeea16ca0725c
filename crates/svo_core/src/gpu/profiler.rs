//! GPU stage times from timestamp queries, summed per stage name over a whole operation.

use super::Context;
use crate::error::Result;

const CAPACITY: u32 = 256;

/// Hands out begin/end timestamp pairs for passes and sums their durations by label.
pub struct Profiler {
    set: Option<wgpu::QuerySet>,
    /// Resolve target and its MAP_READ copy, filled in the same submission as the passes.
    resolve: Option<(wgpu::Buffer, wgpu::Buffer)>,
    labels: Vec<&'static str>,
    period_ns: f64,
    totals: Vec<(&'static str, f64)>,
}

impl Profiler {
    pub fn new(ctx: &Context) -> Result<Profiler> {
        let (set, resolve) = if ctx.info.timestamps {
            let set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("svo.timestamps"),
                ty: wgpu::QueryType::Timestamp,
                count: CAPACITY * 2,
            });
            let size = CAPACITY as u64 * 16;
            let buf = ctx.buffer(
                "svo.timestamps.resolve",
                size,
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            )?;
            let staging = ctx.buffer(
                "svo.timestamps.readback",
                size,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            )?;
            (Some(set), Some((buf, staging)))
        } else {
            (None, None)
        };
        Ok(Profiler {
            set,
            resolve,
            labels: Vec::new(),
            period_ns: ctx.queue.get_timestamp_period() as f64,
            totals: Vec::new(),
        })
    }

    fn next(&mut self, label: &'static str) -> Option<(&wgpu::QuerySet, u32)> {
        let set = self.set.as_ref()?;
        if self.labels.len() as u32 >= CAPACITY {
            return None;
        }
        self.labels.push(label);
        Some((set, (self.labels.len() as u32 - 1) * 2))
    }

    pub fn compute(&mut self, label: &'static str) -> Option<wgpu::ComputePassTimestampWrites<'_>> {
        self.next(label).map(|(set, i)| wgpu::ComputePassTimestampWrites {
            query_set: set,
            beginning_of_pass_write_index: Some(i),
            end_of_pass_write_index: Some(i + 1),
        })
    }

    pub fn render(&mut self, label: &'static str) -> Option<wgpu::RenderPassTimestampWrites<'_>> {
        self.next(label).map(|(set, i)| wgpu::RenderPassTimestampWrites {
            query_set: set,
            beginning_of_pass_write_index: Some(i),
            end_of_pass_write_index: Some(i + 1),
        })
    }

    /// Records the resolve of this submission's queries and their copy to the read-back buffer;
    /// call before `encoder.finish()`.
    pub fn resolve(&self, enc: &mut wgpu::CommandEncoder) {
        if let (Some(set), Some((buf, staging))) = (&self.set, &self.resolve) {
            let n = self.labels.len() as u32 * 2;
            if n > 0 {
                enc.resolve_query_set(set, 0..n, buf, 0);
                enc.copy_buffer_to_buffer(buf, 0, staging, 0, n as u64 * 8);
            }
        }
    }

    /// After the submission completed: adds its durations to the totals and frees the queries.
    pub fn collect(&mut self, ctx: &Context) -> Result<()> {
        let Some((_, staging)) = &self.resolve else {
            return Ok(());
        };
        if self.labels.is_empty() {
            return Ok(());
        }
        let n = self.labels.len() * 16;
        let stamps: Vec<u64> = ctx.map_read_with(staging, |b| bytemuck::pod_collect_to_vec(&b[..n]))?;
        for (i, label) in self.labels.drain(..).enumerate() {
            let ms = stamps[2 * i + 1].saturating_sub(stamps[2 * i]) as f64 * self.period_ns * 1e-6;
            match self.totals.iter_mut().find(|(l, _)| *l == label) {
                Some((_, t)) => *t += ms,
                None => self.totals.push((label, ms)),
            }
        }
        Ok(())
    }

    /// Milliseconds per stage, in first-seen order.
    pub fn totals(&self) -> Vec<(String, f64)> {
        self.totals.iter().map(|(l, t)| (l.to_string(), *t)).collect()
    }
}
