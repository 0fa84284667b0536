//! One client's outgoing queue, bounded whatever the client does.
//!
//! The simulation thread posts, the client's connection thread takes. A live view only ever
//! wants the newest state, so the mailbox holds:
//!
//! - at most one **frame**: a new frame replaces the one not yet taken (a slow client skips
//!   frames instead of falling behind);
//! - at most one **scene**: a new scene (after a reset or a scene change) replaces the one not
//!   yet taken and discards the queued frame, which belonged to the old scene;
//! - at most [`MAX_NOTICES`] **notices** of at most [`MAX_NOTICE_BYTES`] bytes each; when full,
//!   the oldest is dropped.
//!
//! Taking returns the scene first, then the notices in order, then the frame, so the page never
//! sees a frame before the scene it belongs to. The bytes held are therefore at most
//! `scene + frame + MAX_NOTICES · MAX_NOTICE_BYTES`, plus the one message the connection thread
//! is writing ([`Mailbox::set_in_flight`]): a client that stops reading costs a bounded amount
//! of memory, however long it stays connected.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// Notices a mailbox keeps before dropping the oldest.
pub const MAX_NOTICES: usize = 16;
/// Longest notice, bytes; longer ones are cut (on a character boundary by the sender).
pub const MAX_NOTICE_BYTES: usize = 1024;

/// What kind of message a post is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The static scene: replaces a queued scene and drops the queued frame.
    Scene,
    /// A frame: replaces a queued frame.
    Frame,
    /// A notice: queued in order, the oldest dropped beyond [`MAX_NOTICES`].
    Notice,
    /// The scene catalog of a folder: replaces a queued catalog.
    Catalog,
}

#[derive(Default)]
struct Slots {
    catalog: Option<Arc<Vec<u8>>>,
    scene: Option<Arc<Vec<u8>>>,
    notices: VecDeque<Arc<Vec<u8>>>,
    frame: Option<Arc<Vec<u8>>>,
}

impl Slots {
    fn bytes(&self) -> usize {
        let one = |m: &Option<Arc<Vec<u8>>>| m.as_ref().map_or(0, |b| b.len());
        one(&self.catalog)
            + one(&self.scene)
            + one(&self.frame)
            + self.notices.iter().map(|b| b.len()).sum::<usize>()
    }
}

/// A client's bounded outgoing queue (see the module documentation).
#[derive(Default)]
pub struct Mailbox {
    slots: Mutex<Slots>,
    /// Bytes of the message handed to the socket and not yet fully written.
    in_flight: AtomicUsize,
    /// Messages replaced or dropped before the client took them.
    dropped: AtomicUsize,
    /// Set by the connection thread when the client has gone.
    closed: AtomicBool,
}

impl Mailbox {
    /// An empty mailbox, shared between the simulation and the connection thread.
    #[must_use]
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    fn lock(&self) -> MutexGuard<'_, Slots> {
        // A poisoned lock only means a thread panicked while holding it; the slots are
        // always in a valid state between statements, so go on with them.
        self.slots
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Posts a message (never blocks, never grows beyond the bounds above).
    pub fn post(&self, kind: Kind, msg: Arc<Vec<u8>>) {
        let mut s = self.lock();
        let mut dropped = 0;
        match kind {
            Kind::Catalog => dropped += usize::from(s.catalog.replace(msg).is_some()),
            Kind::Scene => {
                dropped += usize::from(s.scene.replace(msg).is_some());
                dropped += usize::from(s.frame.take().is_some());
            }
            Kind::Frame => dropped += usize::from(s.frame.replace(msg).is_some()),
            Kind::Notice => {
                let msg = if msg.len() > MAX_NOTICE_BYTES {
                    Arc::new(msg[..MAX_NOTICE_BYTES].to_vec())
                } else {
                    msg
                };
                s.notices.push_back(msg);
                while s.notices.len() > MAX_NOTICES {
                    s.notices.pop_front();
                    dropped += 1;
                }
            }
        }
        drop(s);
        if dropped > 0 {
            self.dropped.fetch_add(dropped, Ordering::Relaxed);
        }
    }

    /// Takes the next message to send: the catalog, the scene, the notices in order, then the
    /// frame (only when `frame_ok`: the client has acked enough of the frames sent before; a
    /// frame left here keeps being replaced by newer ones). The flag says whether it is a frame.
    #[must_use]
    pub fn take(&self, frame_ok: bool) -> Option<(Arc<Vec<u8>>, bool)> {
        let mut s = self.lock();
        if let Some(m) = s
            .catalog
            .take()
            .or_else(|| s.scene.take())
            .or_else(|| s.notices.pop_front())
        {
            return Some((m, false));
        }
        if frame_ok {
            s.frame.take().map(|m| (m, true))
        } else {
            None
        }
    }

    /// Records the size of the message being written to the socket (0 once it is written).
    pub fn set_in_flight(&self, bytes: usize) {
        self.in_flight.store(bytes, Ordering::Relaxed);
    }

    /// Bytes held for this client: queued messages and the one being written.
    #[must_use]
    pub fn queued_bytes(&self) -> usize {
        self.lock().bytes() + self.in_flight.load(Ordering::Relaxed)
    }

    /// Messages replaced or dropped before the client took them.
    #[must_use]
    pub fn dropped(&self) -> usize {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Marks the client as gone; the simulation thread then forgets the mailbox.
    pub fn close(&self) {
        self.closed.store(true, Ordering::SeqCst);
    }

    /// Whether the client has gone.
    #[must_use]
    pub fn is_closed(&self) -> bool {
        self.closed.load(Ordering::SeqCst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(tag: u8, len: usize) -> Arc<Vec<u8>> {
        Arc::new(vec![tag; len])
    }

    #[test]
    fn frames_replace_each_other_and_the_bytes_stay_bounded() {
        let m = Mailbox::new();
        m.post(Kind::Scene, msg(1, 100));
        for i in 0..10_000u32 {
            m.post(Kind::Frame, msg((i % 200) as u8 + 2, 1000));
            m.post(Kind::Notice, msg(0, 10));
            // Scene + one frame + at most MAX_NOTICES notices, however many were posted.
            assert!(m.queued_bytes() <= 100 + 1000 + MAX_NOTICES * 10);
        }
        assert_eq!(m.dropped(), 9_999 + (10_000 - MAX_NOTICES));
        // Order: the scene, the notices, then only the newest frame, and that only when the
        // client may take one.
        assert_eq!(m.take(false).unwrap().0[0], 1);
        for _ in 0..MAX_NOTICES {
            assert_eq!(m.take(false).unwrap().0.len(), 10);
        }
        assert!(m.take(false).is_none(), "a frame taken while not allowed");
        let (last, is_frame) = m.take(true).unwrap();
        assert!(is_frame);
        assert_eq!((last[0], last.len()), ((9_999 % 200) as u8 + 2, 1000));
        assert!(m.take(true).is_none());
        assert_eq!(m.queued_bytes(), 0);
    }

    #[test]
    fn a_new_scene_discards_the_old_scenes_frame() {
        let m = Mailbox::new();
        m.post(Kind::Scene, msg(1, 10));
        m.post(Kind::Frame, msg(2, 10));
        m.post(Kind::Scene, msg(3, 10));
        assert_eq!(m.take(true).unwrap().0[0], 3);
        assert!(m.take(true).is_none(), "a frame of the old scene was kept");
        m.post(Kind::Frame, msg(4, 10));
        assert_eq!(m.take(true).unwrap().0[0], 4);
    }

    #[test]
    fn long_notices_are_cut() {
        let m = Mailbox::new();
        m.post(Kind::Notice, msg(0, 10 * MAX_NOTICE_BYTES));
        assert_eq!(m.take(true).unwrap().0.len(), MAX_NOTICE_BYTES);
    }
}
