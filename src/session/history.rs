//! Per-episode history: a FIFO of per-call entries that the policy reads and advances, kept
//! outside the model so that one `Arc<Policy>` serves every episode.
//!
//! In `hamlet` mode an entry is the call's n_m moment outputs m'_t ([n_m, d]); in
//! `multi_frame` mode it is the call's preprocessed camera images ([V, H, W, 3]); in
//! `single_frame` mode the window has length 1 and is never read.
//!
//! The window reads the calls a fixed number of calls back from the current one, oldest
//! first: T entries `stride` calls apart in the paper's window, possibly with a few nearer
//! ones (`hamlet.history_recent`). A policy trained on history frames k steps apart and served
//! `k / stride` actions per call therefore sees its history at exactly the training offsets
//! −(T−1)·k … −k, 0 (`--actions-per-call`); with stride 1 (whole chunks) the window is the last
//! T calls.

use std::collections::VecDeque;

use candle_core::{Result, Tensor};

/// The last `max offset + 1` entries of an episode, oldest first; the window reads the entries
/// its offsets (in calls back from the newest) name.
///
/// Seeded at the first push by repeating that entry (the authors' inference code does the
/// same, and it matches training samples clamped at the episode start).
#[derive(Debug, Clone)]
pub struct EpisodeMemory {
    /// Calls back of each window entry, strictly decreasing, ending at 0 (the current call).
    offsets: Vec<usize>,
    entries: VecDeque<Tensor>,
    pushes: u64,
}

impl EpisodeMemory {
    /// A window of `capacity` consecutive calls.
    pub fn new(capacity: usize) -> Self {
        Self::with_stride(capacity, 1)
    }

    /// A window of `capacity` calls, `stride` calls apart.
    pub fn with_stride(capacity: usize, stride: usize) -> Self {
        let stride = stride.max(1);
        Self::with_offsets((0..capacity.max(1)).rev().map(|j| j * stride).collect())
    }

    /// A window of the calls `offsets` back from the current one (in any order; repeats are
    /// read once and the current call is always included).
    pub fn with_offsets(mut offsets: Vec<usize>) -> Self {
        offsets.push(0);
        offsets.sort_unstable_by(|a, b| b.cmp(a));
        offsets.dedup();
        EpisodeMemory {
            entries: VecDeque::with_capacity(offsets[0] + 1),
            offsets,
            pushes: 0,
        }
    }

    /// Entries held: the newest and the `max offset` calls before it.
    fn kept(&self) -> usize {
        self.offsets[0] + 1
    }

    /// Entries in the window, the current call included.
    pub fn capacity(&self) -> usize {
        self.offsets.len()
    }

    /// Calls back of each window entry, oldest first, 0 (the current call) last.
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }

    /// True before the first step.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// How many window entries after the newest push are real calls rather than the seed
    /// repeated for offsets reaching before the episode start (1 after the seed, at most
    /// `capacity`).
    pub fn filled(&self) -> usize {
        match self.pushes {
            0 => 0,
            p => self.offsets.iter().filter(|&&o| (o as u64) < p).count(),
        }
    }

    /// The window as it would be after pushing `entry`, without changing `self`: the policy
    /// computes with this and commits with [`EpisodeMemory::push`] only once the step succeeded.
    pub fn window_with(&self, entry: &Tensor) -> Vec<Tensor> {
        if self.entries.is_empty() {
            return vec![entry.clone(); self.capacity()];
        }
        // `entries` is full from the first push on, so every index below is in range: the
        // entry `back` calls before the one being added is at `len − back`.
        let len = self.entries.len();
        self.offsets
            .iter()
            .map(|&back| match back {
                0 => entry.clone(),
                _ => self.entries[len - back].clone(),
            })
            .collect()
    }

    /// Appends `entry`, dropping the oldest; the first push fills the whole buffer with it.
    pub fn push(&mut self, entry: Tensor) {
        if self.entries.is_empty() {
            self.entries.extend(std::iter::repeat_n(entry, self.kept()));
        } else {
            self.entries.pop_front();
            self.entries.push_back(entry);
        }
        self.pushes += 1;
    }

    /// The window after the newest push (the entries its offsets name, newest last), oldest
    /// first.
    pub fn entries(&self) -> impl Iterator<Item = &Tensor> {
        // Once seeded the buffer always holds `max offset + 1` entries, so every index is in
        // range; before the first push it is empty and so is the window.
        let len = self.entries.len();
        let offsets = if len == 0 { &[][..] } else { &self.offsets[..] };
        offsets
            .iter()
            .map(move |&back| &self.entries[len - 1 - back])
    }

    /// Bytes held by the buffer's tensors (what the `hamlet_episode_memory_bytes` gauge sums):
    /// with a stride, the calls between the window's entries are held too.
    pub fn bytes(&self) -> usize {
        self.entries
            .iter()
            .map(|t| t.elem_count() * t.dtype().size_in_bytes())
            .sum()
    }

    /// The window's entries (see [`EpisodeMemory::entries`]) concatenated along dimension 0.
    pub fn stacked(&self) -> Result<Option<Tensor>> {
        if self.entries.is_empty() {
            return Ok(None);
        }
        let v: Vec<&Tensor> = self.entries().collect();
        Tensor::cat(&v, 0).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn entry(v: f32) -> Tensor {
        Tensor::full(v, (2, 3), &Device::Cpu).unwrap()
    }

    fn firsts(m: &EpisodeMemory) -> Vec<f32> {
        m.entries()
            .map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0])
            .collect()
    }

    #[test]
    fn first_push_seeds_the_whole_window() {
        let mut m = EpisodeMemory::new(4);
        assert!(m.is_empty());
        assert_eq!(m.filled(), 0);
        m.push(entry(7.0));
        assert_eq!(firsts(&m), vec![7.0; 4]);
        assert_eq!(m.filled(), 1);
        assert_eq!(m.stacked().unwrap().unwrap().dims(), &[8, 3]);
    }

    #[test]
    fn later_pushes_roll_oldest_out() {
        let mut m = EpisodeMemory::new(3);
        for v in [1.0, 2.0, 3.0, 4.0] {
            m.push(entry(v));
        }
        assert_eq!(firsts(&m), vec![2.0, 3.0, 4.0]);
        assert_eq!(m.filled(), 3);
        assert_eq!(m.bytes(), 3 * 6 * 4);
    }

    #[test]
    fn window_with_does_not_mutate() {
        let mut m = EpisodeMemory::new(3);
        let w: Vec<f32> = m
            .window_with(&entry(5.0))
            .iter()
            .map(|t| t.to_vec2::<f32>().unwrap()[0][0])
            .collect();
        assert_eq!(w, vec![5.0; 3]);
        assert!(m.is_empty());
        m.push(entry(1.0));
        m.push(entry(2.0));
        let w: Vec<f32> = m
            .window_with(&entry(9.0))
            .iter()
            .map(|t| t.to_vec2::<f32>().unwrap()[0][0])
            .collect();
        assert_eq!(w, vec![1.0, 2.0, 9.0]);
        assert_eq!(firsts(&m), vec![1.0, 1.0, 2.0]);
    }

    #[test]
    fn a_strided_window_reads_every_stride_th_call_back_from_the_current_one() {
        let mut m = EpisodeMemory::with_stride(3, 2);
        let window = |m: &EpisodeMemory, v: f32| -> Vec<f32> {
            m.window_with(&entry(v))
                .iter()
                .map(|t| t.to_vec2::<f32>().unwrap()[0][0])
                .collect()
        };
        // Before any call: the current entry fills the window (clamped at the episode start).
        assert_eq!(window(&m, 0.0), vec![0.0; 3]);
        m.push(entry(0.0));
        assert_eq!(m.filled(), 1);
        assert_eq!(window(&m, 1.0), vec![0.0, 0.0, 1.0]);
        m.push(entry(1.0));
        // Call 2's window reaches back 2 and 4 calls: call 0, and call 0 again (clamped).
        assert_eq!(window(&m, 2.0), vec![0.0, 0.0, 2.0]);
        assert_eq!(m.filled(), 1, "call 1 is not in the window after it");
        m.push(entry(2.0));
        assert_eq!(m.filled(), 2);
        assert_eq!(window(&m, 3.0), vec![0.0, 1.0, 3.0]);
        for v in [3.0, 4.0, 5.0] {
            m.push(entry(v));
        }
        assert_eq!(window(&m, 6.0), vec![2.0, 4.0, 6.0]);
        // The window after the newest push (call 5): calls 1, 3, 5; the buffer holds 5 calls.
        assert_eq!(firsts(&m), vec![1.0, 3.0, 5.0]);
        assert_eq!(m.filled(), 3);
        assert_eq!(m.bytes(), 5 * 6 * 4);
        assert_eq!(m.stacked().unwrap().unwrap().dims(), &[6, 3]);
    }

    #[test]
    fn stride_one_is_the_plain_window() {
        let (mut plain, mut strided) = (EpisodeMemory::new(4), EpisodeMemory::with_stride(4, 1));
        for v in [1.0, 2.0, 3.0, 4.0, 5.0] {
            plain.push(entry(v));
            strided.push(entry(v));
            assert_eq!(firsts(&plain), firsts(&strided));
            assert_eq!(plain.filled(), strided.filled());
        }
    }

    #[test]
    fn a_mixed_window_reads_the_spaced_calls_and_the_recent_ones() {
        // Calls 4 and 8 back (the spaced entries), 1 back (a recent one) and the current call.
        let mut m = EpisodeMemory::with_offsets(vec![8, 4, 1]);
        assert_eq!(m.offsets(), &[8, 4, 1, 0]);
        assert_eq!(m.capacity(), 4);
        let window = |m: &EpisodeMemory, v: f32| -> Vec<f32> {
            m.window_with(&entry(v))
                .iter()
                .map(|t| t.to_vec2::<f32>().unwrap()[0][0])
                .collect()
        };
        assert_eq!(window(&m, 0.0), vec![0.0; 4]);
        m.push(entry(0.0));
        assert_eq!(m.filled(), 1);
        assert_eq!(window(&m, 1.0), vec![0.0, 0.0, 0.0, 1.0]);
        for v in 1..=5 {
            m.push(entry(v as f32));
        }
        // Call 6: 8 back is before the start (call 0, clamped), 4 back is call 2, 1 back call 5.
        assert_eq!(window(&m, 6.0), vec![0.0, 2.0, 5.0, 6.0]);
        // After call 5: 8 back clamps, 4 back is call 1, 1 back call 4.
        assert_eq!(firsts(&m), vec![0.0, 1.0, 4.0, 5.0]);
        assert_eq!(m.filled(), 3, "calls 1, 4, 5; the oldest entry is the seed");
        for v in 6..=20 {
            m.push(entry(v as f32));
        }
        assert_eq!(firsts(&m), vec![12.0, 16.0, 19.0, 20.0]);
        assert_eq!(m.filled(), 4);
        assert_eq!(
            m.bytes(),
            9 * 6 * 4,
            "the calls between entries are held too"
        );
        assert_eq!(m.stacked().unwrap().unwrap().dims(), &[8, 3]);
    }

    #[test]
    fn offsets_are_read_once_each_and_always_include_the_current_call() {
        let m = EpisodeMemory::with_offsets(vec![2, 6, 2]);
        assert_eq!(m.offsets(), &[6, 2, 0]);
        assert_eq!(EpisodeMemory::with_stride(3, 2).offsets(), &[4, 2, 0]);
        assert_eq!(EpisodeMemory::new(1).offsets(), &[0]);
        assert_eq!(EpisodeMemory::with_offsets(vec![]).offsets(), &[0]);
    }
}
