#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
//!
//! ## Threads
//!
//! Three kinds of thread: one simulation thread ([`sim`]) that owns the world and steps it in
//! real time; one acceptor; one thread per connection ([`http`]) that serves the embedded page
//! (three.js, vendored, pinned at 0.170.0) or speaks the binary [`protocol`] over a WebSocket.
//! The page draws the scene with an orbit camera and sends commands (play, pause, step,
//! reset, speed, parameters); every command is decoded and checked before the simulation sees
//! it, and refused ones are answered with a notice.
//!
//! ## Under abuse
//!
//! - Each client's outgoing queue is a [`mailbox::Mailbox`]: the newest frame replaces an
//!   unsent one, so a client that reads slowly (or not at all) skips frames and holds a
//!   bounded number of bytes ([`Server::queued_bytes`]); the simulation never waits for it.
//! - A request has [`ViewOptions::request_deadline`] for its *whole* head (not per read), and
//!   a file response as long again to be written; then the connection is closed.
//! - Connections that are not WebSocket sessions (reading a head, writing a file) are at most
//!   [`MAX_SHORT`]; a new one beyond that closes the *oldest*, so connections that send their
//!   head slowly cannot lock a browser out, which sends its head at once. Sessions are at most
//!   [`MAX_SESSIONS`]; a further upgrade gets `503`.
//! - A head longer than 8 KiB gets `431`, a late one `408`, any other refusal its 4xx/5xx, and
//!   the rest of the request is read and discarded (up to 4 MiB or 2 s) before the close, so
//!   the client sees the answer and not a reset.

pub mod catalog;
pub mod http;
pub mod mailbox;
pub mod params;
pub mod protocol;
pub mod sim;

pub use catalog::Catalog;
use mailbox::Mailbox;
use std::collections::VecDeque;
use std::net::{IpAddr, Ipv4Addr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, mpsc};
use std::thread::JoinHandle;
use std::time::Duration;
use vsim_sim_runner::RunError;
use vsim_sim_runner::Scene;

/// WebSocket sessions served at once; a further upgrade is answered `503`.
pub const MAX_SESSIONS: usize = 32;
/// Commands (from all clients) waiting for the simulation thread; a sender beyond this waits.
pub const COMMAND_QUEUE: usize = 256;
/// Short-lived connections (reading a request head, writing a file) at once; a new one beyond
/// this closes the oldest.
pub const MAX_SHORT: usize = 64;

/// Where the viewer listens, and how long a request may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ViewOptions {
    /// Address to bind; `127.0.0.1` by default.
    pub host: IpAddr,
    /// Port; `0` picks a free one.
    pub port: u16,
    /// Time a client has to send its whole request head, and again to take a file response
    /// (5 s by default).
    pub request_deadline: Duration,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: 8080,
            request_deadline: Duration::from_secs(5),
        }
    }
}

/// Counters of what the connections did, for tests and diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Short-lived connections open now (reading a head or writing a file).
    pub short: usize,
    /// WebSocket sessions open now.
    pub sessions: usize,
    /// Short-lived connections closed to make room for a newer one.
    pub evicted: usize,
    /// Requests answered `408` because their head missed the deadline.
    pub timed_out: usize,
    /// Requests answered `431` (head too large).
    pub too_large: usize,
}

/// State shared by the acceptor, the connections and the [`Server`] handle.
#[derive(Default)]
pub(crate) struct Shared {
    /// Short-lived connections, oldest first: id and a handle to close it with.
    short: Mutex<VecDeque<(u64, TcpStream)>>,
    /// Mailboxes of the open sessions.
    mailboxes: Mutex<Vec<(u64, Arc<Mailbox>)>>,
    sessions: AtomicUsize,
    evicted: AtomicUsize,
    timed_out: AtomicUsize,
    too_large: AtomicUsize,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Shared {
    /// Registers a short-lived connection, closing the oldest when there are [`MAX_SHORT`].
    fn admit(&self, id: u64, stream: &TcpStream) {
        let mut short = lock(&self.short);
        while short.len() >= MAX_SHORT {
            if let Some((_, old)) = short.pop_front() {
                let _ = old.shutdown(Shutdown::Both);
                self.evicted.fetch_add(1, Ordering::Relaxed);
            }
        }
        if let Ok(handle) = stream.try_clone() {
            short.push_back((id, handle));
        }
    }

    /// The connection is no longer short-lived (it ended or became a session).
    pub(crate) fn leave_short(&self, id: u64) {
        lock(&self.short).retain(|(i, _)| *i != id);
    }

    /// Takes a session slot, or `false` when all [`MAX_SESSIONS`] are taken.
    pub(crate) fn begin_session(&self, id: u64, mailbox: &Arc<Mailbox>) -> bool {
        let taken = self
            .sessions
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| {
                (n < MAX_SESSIONS).then_some(n + 1)
            })
            .is_ok();
        if taken {
            lock(&self.mailboxes).push((id, Arc::clone(mailbox)));
        }
        taken
    }

    pub(crate) fn end_session(&self, id: u64) {
        lock(&self.mailboxes).retain(|(i, _)| *i != id);
        self.sessions.fetch_sub(1, Ordering::SeqCst);
    }

    pub(crate) fn count_timeout(&self) {
        self.timed_out.fetch_add(1, Ordering::Relaxed);
    }

    pub(crate) fn count_too_large(&self) {
        self.too_large.fetch_add(1, Ordering::Relaxed);
    }
}

/// A running viewer.
pub struct Server {
    addr: SocketAddr,
    to_sim: mpsc::SyncSender<sim::ToSim>,
    stop: Arc<AtomicBool>,
    shared: Arc<Shared>,
    acceptor: Option<JoinHandle<()>>,
    sim: Option<JoinHandle<Result<(), RunError>>>,
}

impl Server {
    /// Builds the world, binds the listener and starts the threads, for one scene.
    ///
    /// # Errors
    /// [`RunError::Scene`] when the world cannot be built, [`RunError::Usage`] when the address
    /// cannot be bound.
    pub fn start(scene: Scene, options: ViewOptions) -> Result<Self, RunError> {
        Self::start_catalog(Catalog::single("scene", scene), options)
    }

    /// Like [`Server::start`], for the scenes of a catalog (the first is shown first; the page
    /// picks among them).
    ///
    /// # Errors
    /// As [`Server::start`], for the first scene (the others are built when picked, and a
    /// failure then is a notice).
    pub fn start_catalog(catalog: Catalog, options: ViewOptions) -> Result<Self, RunError> {
        // Build once here so a bad scene fails before anything listens.
        let first = catalog
            .get(0)
            .ok_or_else(|| RunError::Usage("no scene to view".into()))?;
        drop(vsim_sim_runner::World::new(&first.scene)?);
        let listener = TcpListener::bind((options.host, options.port)).map_err(|e| {
            RunError::Usage(format!(
                "cannot listen on {}:{}: {e}",
                options.host, options.port
            ))
        })?;
        let addr = listener
            .local_addr()
            .map_err(|e| RunError::Usage(format!("cannot read the bound address: {e}")))?;
        // Bounded: a client that floods commands waits for the simulation (its own connection
        // stalls), instead of growing the queue.
        let (to_sim, rx) = mpsc::sync_channel(COMMAND_QUEUE);
        let sim = std::thread::Builder::new()
            .name("vsim-sim".into())
            .spawn(move || sim::run(catalog, &rx))
            .map_err(|e| RunError::Usage(format!("cannot start the simulation thread: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Shared::default());
        let acceptor = {
            let (stop, to_sim, shared) = (Arc::clone(&stop), to_sim.clone(), Arc::clone(&shared));
            let deadline = options.request_deadline;
            std::thread::Builder::new()
                .name("vsim-accept".into())
                .spawn(move || accept(&listener, &stop, &to_sim, &shared, deadline))
                .map_err(|e| RunError::Usage(format!("cannot start the acceptor: {e}")))?
        };
        Ok(Self {
            addr,
            to_sim,
            stop,
            shared,
            acceptor: Some(acceptor),
            sim: Some(sim),
        })
    }

    /// The address it listens on.
    #[must_use]
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Bytes held for all clients: queued messages and the ones being written. Bounded by
    /// [`MAX_SESSIONS`] times a mailbox's bound, however the clients read.
    #[must_use]
    pub fn queued_bytes(&self) -> usize {
        lock(&self.shared.mailboxes)
            .iter()
            .map(|(_, m)| m.queued_bytes())
            .sum()
    }

    /// Messages dropped (replaced by newer ones) before the clients took them, over all open
    /// sessions.
    #[must_use]
    pub fn dropped_messages(&self) -> usize {
        lock(&self.shared.mailboxes)
            .iter()
            .map(|(_, m)| m.dropped())
            .sum()
    }

    /// What the connections are doing and did.
    #[must_use]
    pub fn stats(&self) -> Stats {
        Stats {
            short: lock(&self.shared.short).len(),
            sessions: self.shared.sessions.load(Ordering::SeqCst),
            evicted: self.shared.evicted.load(Ordering::Relaxed),
            timed_out: self.shared.timed_out.load(Ordering::Relaxed),
            too_large: self.shared.too_large.load(Ordering::Relaxed),
        }
    }

    /// The page's address, to open in a browser.
    #[must_use]
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Blocks until the simulation thread ends (it ends only on [`Server::shutdown`] from
    /// elsewhere, or with an error).
    ///
    /// # Errors
    /// The simulation thread's error.
    pub fn wait(mut self) -> Result<(), RunError> {
        let result = self.sim.take().map_or(Ok(()), |h| {
            h.join()
                .unwrap_or_else(|_| Err(RunError::Usage("the simulation thread panicked".into())))
        });
        self.stop_acceptor();
        result
    }

    fn stop_acceptor(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // Wake the acceptor with a connection of our own.
        let _ = std::net::TcpStream::connect(self.addr);
        if let Some(h) = self.acceptor.take() {
            let _ = h.join();
        }
    }

    /// Stops the simulation and the acceptor (open sessions end when their page leaves).
    pub fn shutdown(mut self) {
        let _ = self.to_sim.send(sim::ToSim::Shutdown);
        if let Some(h) = self.sim.take() {
            let _ = h.join();
        }
        self.stop_acceptor();
    }
}

fn accept(
    listener: &TcpListener,
    stop: &AtomicBool,
    to_sim: &mpsc::SyncSender<sim::ToSim>,
    shared: &Arc<Shared>,
    deadline: Duration,
) {
    let ids = AtomicU64::new(1);
    for stream in listener.incoming() {
        if stop.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        let id = ids.fetch_add(1, Ordering::Relaxed);
        shared.admit(id, &stream);
        let (to_sim, conn_shared) = (to_sim.clone(), Arc::clone(shared));
        let spawned = std::thread::Builder::new()
            .name(format!("vsim-conn-{id}"))
            .spawn(move || {
                http::serve(stream, id, &to_sim, &conn_shared, deadline);
                conn_shared.leave_short(id);
            });
        if spawned.is_err() {
            // The closure and its stream are dropped: the connection closes.
            shared.leave_short(id);
        }
    }
}
