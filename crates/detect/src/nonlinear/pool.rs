//! Recycled values for the bank's snapshots, forks and logged blocks.
//!
//! A snapshot copies the tracker (its variants and `v_f` grid copies, each an ARZ plant with
//! about twenty buffers), and a fork copies a variant; both happen every few seconds of a run,
//! and both are dropped as they age. A [`Pool`] keeps the dropped values and copies into them
//! with `clone_from`, which reuses their buffers: in steady operation the bank allocates nothing
//! for them. Values are bit-identical to fresh clones (`clone_from` is a copy).

/// Dropped values kept for reuse, at most [`Pool::CAP`]. Cloning a pool gives an empty one: a
/// cloned bank (a campaign's fork of a run) recycles its own values.
#[derive(Debug)]
pub(super) struct Pool<T>(Vec<T>);

impl<T> Default for Pool<T> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

impl<T> Clone for Pool<T> {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl<T: Clone> Pool<T> {
    /// At most this many values are kept (beyond it they are dropped): bounded memory.
    pub const CAP: usize = 256;

    /// A copy of `src`, made in a recycled value when one is free.
    pub fn copy_of(&mut self, src: &T) -> T {
        match self.0.pop() {
            Some(mut t) => {
                t.clone_from(src);
                t
            }
            None => src.clone(),
        }
    }

    /// A recycled value to fill, if one is free.
    pub fn take(&mut self) -> Option<T> {
        self.0.pop()
    }

    /// Keeps `t` for reuse.
    pub fn put(&mut self, t: T) {
        if self.0.len() < Self::CAP {
            self.0.push(t);
        }
    }

    /// The values kept.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.0.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_reuse_and_equal_their_source() {
        let mut p: Pool<Vec<f64>> = Pool::default();
        let src = vec![1.0, 2.0, 3.0];
        let a = p.copy_of(&src);
        assert_eq!(a, src);
        let ptr = a.as_ptr();
        p.put(a);
        let b = p.copy_of(&vec![4.0, 5.0]);
        // the recycled buffer is reused
        assert_eq!(b.as_ptr(), ptr);
        assert_eq!(b, vec![4.0, 5.0]);
        assert_eq!(p.clone().len(), 0);
        for _ in 0..Pool::<Vec<f64>>::CAP + 10 {
            p.put(Vec::new());
        }
        assert_eq!(p.len(), Pool::<Vec<f64>>::CAP);
    }
}
