//! An array of u32 words on the GPU split into pages (`gpu::pages` has the rules): the payload
//! of a level and of a scene, bound page by page.

use crate::error::Result;
use crate::gpu::context::GpuContext;

/// An array of u32 words split into pages of 2^shift words.
pub struct Paged {
    /// The pages, each a storage buffer of at most 2^shift words (the last may be shorter).
    pub pages: Vec<wgpu::Buffer>,
    /// log2 of the words per page.
    pub shift: u32,
    /// Words in all.
    pub words: u64,
    /// Stands in for pages a stage binds beyond the array's own.
    spare: wgpu::Buffer,
}

impl Paged {
    /// Words per page.
    pub fn page_words(&self) -> u64 {
        1 << self.shift
    }

    fn spans(words: u64, shift: u32) -> Vec<u64> {
        let pw = 1u64 << shift;
        let n = words.div_ceil(pw).max(1);
        (0..n).map(|p| (words - p * pw).min(pw)).collect()
    }

    /// An uninitialised array of `words` (zero-filled before its first use).
    pub fn new(ctx: &GpuContext, label: &str, words: u64, shift: u32) -> Self {
        Self::made(ctx, label, words, shift, GpuContext::storage)
    }

    /// An array of `words` whose every word a pass writes before any is read (a level's
    /// payload): not zero-filled first where the backend allows (`GpuContext::storage_written`).
    pub fn written(ctx: &GpuContext, label: &str, words: u64, shift: u32) -> Self {
        Self::made(ctx, label, words, shift, GpuContext::storage_written)
    }

    fn made(
        ctx: &GpuContext,
        label: &str,
        words: u64,
        shift: u32,
        make: fn(&GpuContext, &str, u64) -> wgpu::Buffer,
    ) -> Self {
        let pages = Self::spans(words, shift)
            .iter()
            .enumerate()
            .map(|(p, &w)| make(ctx, &format!("{label} page {p}"), w * 4))
            .collect();
        Self {
            pages,
            shift,
            words,
            spare: ctx.storage("spare page", 16),
        }
    }

    /// The array holding `data`.
    pub fn init(ctx: &GpuContext, label: &str, data: &[u32], shift: u32) -> Self {
        let pw = 1usize << shift;
        let pages = if data.is_empty() {
            vec![ctx.storage_init(&format!("{label} page 0"), &[])]
        } else {
            data.chunks(pw)
                .enumerate()
                .map(|(p, c)| {
                    ctx.storage_init(&format!("{label} page {p}"), bytemuck::cast_slice(c))
                })
                .collect()
        };
        Self {
            pages,
            shift,
            words: data.len() as u64,
            spare: ctx.storage("spare page", 16),
        }
    }

    /// The buffer bound as page `p`: a page of this array, or a spare where a stage binds
    /// more pages than the array has.
    pub fn page(&self, p: usize) -> &wgpu::Buffer {
        self.pages.get(p).unwrap_or(&self.spare)
    }

    /// The `n` buffers a stage binding `n` pages gets (`Stage::bind_paged`).
    pub fn bound(&self, n: u32) -> Vec<&wgpu::Buffer> {
        (0..n as usize).map(|p| self.page(p)).collect()
    }

    /// Bytes in all.
    pub fn bytes(&self) -> u64 {
        self.words * 4
    }

    /// Words [start, start + n) back on the CPU.
    pub fn read(&self, ctx: &GpuContext, start: u64, n: u64) -> Result<Vec<u32>> {
        let mut out = Vec::with_capacity(n as usize);
        for (p, at, len) in self.split(start, n) {
            out.extend(ctx.read_u32s(&self.pages[p], at, len)?);
        }
        Ok(out)
    }

    /// (page, word within it, words) of the runs that words [start, start + n) occupy.
    fn split(&self, start: u64, n: u64) -> Vec<(usize, u64, u64)> {
        let pw = self.page_words();
        let mut runs = Vec::new();
        let (mut i, end) = (start, start + n);
        while i < end {
            let p = i / pw;
            let at = i % pw;
            let len = (pw - at).min(end - i);
            runs.push((p as usize, at, len));
            i += len;
        }
        runs
    }

    /// Records a copy of `n` words of `src` from word `from` into this array at word `to`,
    /// split wherever either side crosses a page.
    pub fn copy_from(
        &self,
        enc: &mut wgpu::CommandEncoder,
        src: &Paged,
        from: u64,
        to: u64,
        n: u64,
    ) {
        let mut done = 0;
        while done < n {
            let (sp, sa, sl) = src.split(from + done, n - done)[0];
            let (dp, da, dl) = self.split(to + done, n - done)[0];
            let len = sl.min(dl);
            enc.copy_buffer_to_buffer(&src.pages[sp], sa * 4, &self.pages[dp], da * 4, len * 4);
            done += len;
        }
    }
}
