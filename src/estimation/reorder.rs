//! A reorder buffer across cameras: detections go in in arrival order and come out in stamp
//! order, each held until every camera has reported past its stamp or a bounded wait (in data
//! time) has expired. This is the reference Spot estimator's time-ordered queue
//! (brule-reference.md section 10) with a bound, so a dead camera delays the others by at most
//! `max_wait` instead of forever.
//!
//! A camera "reports" through [`ReorderBuffer::heartbeat`] (it has delivered everything
//! stamped at or before that time: call it after each processed frame, with or without
//! detections). A detection stamped `s` also tells that its camera is past everything before
//! `s`, since each camera delivers its frames in order.

use std::collections::BTreeMap;

use super::validate::RejectReason;
use crate::types::Stamp;

/// Holds items stamped by several sources and releases them in stamp order.
#[derive(Clone, Debug)]
pub struct ReorderBuffer<T> {
    /// Per camera: everything stamped at or before this has been delivered.
    watermarks: Vec<Option<Stamp>>,
    max_wait_ns: i64,
    /// Keyed by (stamp, camera, arrival sequence) so ties release deterministically.
    items: BTreeMap<(Stamp, usize, u64), T>,
    seq: u64,
    /// Stamp of the last released item: later arrivals before it are out of order.
    released_up_to: Option<Stamp>,
}

impl<T> ReorderBuffer<T> {
    /// A buffer for `num_cameras` sources that waits at most `max_wait_s` of data time.
    pub fn new(num_cameras: usize, max_wait_s: f64) -> Self {
        Self {
            watermarks: vec![None; num_cameras],
            max_wait_ns: (max_wait_s * 1e9).round() as i64,
            items: BTreeMap::new(),
            seq: 0,
            released_up_to: None,
        }
    }

    /// Number of held items.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True if nothing is held.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Adds an item from `camera` stamped `stamp`. Refused if the camera is unknown or the
    /// stamp is before an item already released.
    pub fn push(&mut self, camera: usize, stamp: Stamp, item: T) -> Result<(), RejectReason> {
        let wm = self
            .watermarks
            .get_mut(camera)
            .ok_or(RejectReason::UnknownCamera)?;
        if self.released_up_to.is_some_and(|r| stamp < r) {
            return Err(RejectReason::TimeWentBackwards);
        }
        let implied = Stamp {
            nanos: stamp.nanos.saturating_sub(1),
        };
        *wm = Some(wm.map_or(implied, |w| w.max(implied)));
        self.items.insert((stamp, camera, self.seq), item);
        self.seq += 1;
        Ok(())
    }

    /// `camera` has delivered everything stamped at or before `stamp`. A heartbeat older
    /// than the camera's previous one is refused (its watermark never moves back).
    pub fn heartbeat(&mut self, camera: usize, stamp: Stamp) -> Result<(), RejectReason> {
        let wm = self
            .watermarks
            .get_mut(camera)
            .ok_or(RejectReason::UnknownCamera)?;
        match wm {
            Some(w) if stamp < *w => Err(RejectReason::TimeWentBackwards),
            _ => {
                *wm = Some(stamp);
                Ok(())
            }
        }
    }

    /// Everything stamped at or before the returned time may be released at `now`: the
    /// latest of (the oldest camera watermark, if every camera has reported) and
    /// `now - max_wait`.
    pub fn horizon(&self, now: Stamp) -> Stamp {
        let waited = Stamp {
            nanos: now.nanos.saturating_sub(self.max_wait_ns),
        };
        let all_reported = self
            .watermarks
            .iter()
            .try_fold(None::<Stamp>, |acc, w| {
                w.map(|w| Some(acc.map_or(w, |a: Stamp| a.min(w))))
            })
            .flatten();
        match all_reported {
            Some(w) => w.max(waited),
            None => waited,
        }
    }

    /// The stamp of the oldest held item.
    pub fn peek_stamp(&self) -> Option<Stamp> {
        self.items.keys().next().map(|k| k.0)
    }

    /// Removes and returns the oldest held item, whether or not it is ready (the caller
    /// compares [`peek_stamp`](Self::peek_stamp) with [`horizon`](Self::horizon)).
    pub fn pop_oldest(&mut self) -> Option<(Stamp, T)> {
        let ((stamp, _, _), item) = self.items.pop_first()?;
        self.released_up_to = Some(self.released_up_to.map_or(stamp, |r| r.max(stamp)));
        Some((stamp, item))
    }

    /// Removes and returns every item ready at `now`, in stamp order.
    pub fn release(&mut self, now: Stamp) -> Vec<(Stamp, T)> {
        let h = self.horizon(now);
        let mut out = Vec::new();
        while self.peek_stamp().is_some_and(|s| s <= h) {
            if let Some(x) = self.pop_oldest() {
                out.push(x);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(m: i64) -> Stamp {
        Stamp {
            nanos: m * 1_000_000,
        }
    }

    #[test]
    fn releases_in_stamp_order_across_three_cameras() {
        let mut buf = ReorderBuffer::new(3, 10.0);
        // Arrival order is scrambled across cameras; each camera is in order on its own.
        let arrivals = [
            (1, 30, "c1@30"),
            (0, 10, "c0@10"),
            (2, 20, "c2@20"),
            (0, 40, "c0@40"),
            (1, 35, "c1@35"),
            (2, 25, "c2@25"),
            (0, 50, "c0@50"),
        ];
        for (cam, t, name) in arrivals {
            buf.push(cam, ms(t), name).unwrap();
        }
        // Camera 2 has only shown it is past 24 ms: nothing after that may go.
        let out: Vec<_> = buf.release(ms(60)).into_iter().map(|x| x.1).collect();
        assert_eq!(out, vec!["c0@10", "c2@20"]);
        buf.heartbeat(2, ms(45)).unwrap();
        buf.heartbeat(1, ms(45)).unwrap();
        let out: Vec<_> = buf.release(ms(60)).into_iter().map(|x| x.1).collect();
        // Camera 0 is past 49 (it sent 50), 1 and 2 past 45.
        assert_eq!(out, vec!["c2@25", "c1@30", "c1@35", "c0@40"]);
        buf.heartbeat(1, ms(60)).unwrap();
        buf.heartbeat(2, ms(60)).unwrap();
        buf.heartbeat(0, ms(60)).unwrap();
        let out: Vec<_> = buf.release(ms(60)).into_iter().map(|x| x.1).collect();
        assert_eq!(out, vec!["c0@50"]);
        assert!(buf.is_empty());
    }

    #[test]
    fn bounded_wait_releases_when_a_camera_is_silent() {
        let mut buf = ReorderBuffer::new(3, 0.5);
        buf.push(0, ms(100), 'a').unwrap();
        buf.push(1, ms(120), 'b').unwrap();
        // Camera 2 never reports. Before 100 + 500 ms nothing is released...
        assert!(buf.release(ms(599)).is_empty());
        // ...at 600 ms 'a' has waited its 500 ms, 'b' has not.
        assert_eq!(buf.release(ms(600)), vec![(ms(100), 'a')]);
        assert!(buf.release(ms(619)).is_empty());
        assert_eq!(buf.release(ms(620)), vec![(ms(120), 'b')]);
        // A straggler from camera 2 older than what was released is refused.
        assert_eq!(
            buf.push(2, ms(110), 'c'),
            Err(RejectReason::TimeWentBackwards)
        );
        assert_eq!(buf.push(2, ms(120), 'd'), Ok(()));
    }

    #[test]
    fn unknown_camera_and_backwards_heartbeat_are_refused() {
        let mut buf = ReorderBuffer::<()>::new(2, 0.5);
        assert_eq!(buf.push(2, ms(1), ()), Err(RejectReason::UnknownCamera));
        assert_eq!(buf.heartbeat(5, ms(1)), Err(RejectReason::UnknownCamera));
        buf.heartbeat(0, ms(10)).unwrap();
        assert_eq!(
            buf.heartbeat(0, ms(9)),
            Err(RejectReason::TimeWentBackwards)
        );
    }

    #[test]
    fn same_frame_detections_wait_for_the_frame_heartbeat() {
        let mut buf = ReorderBuffer::new(1, 10.0);
        buf.push(0, ms(10), 1).unwrap();
        // The camera has only implied "past 10 ms - 1 ns": a second tag of the same frame may come.
        assert!(buf.release(ms(11)).is_empty());
        buf.push(0, ms(10), 2).unwrap();
        buf.heartbeat(0, ms(10)).unwrap();
        let out: Vec<_> = buf.release(ms(11)).into_iter().map(|x| x.1).collect();
        assert_eq!(out, vec![1, 2]);
    }
}
