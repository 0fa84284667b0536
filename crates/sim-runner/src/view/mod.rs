//! `vsim view`: a live, interactive viewer in the browser.
//!
//! Three kinds of thread: one simulation thread ([`sim`]) that owns the world and steps it in
//! real time; one acceptor; one thread per connection ([`http`]) that serves the embedded page
//! (three.js, vendored, pinned at 0.170.0) or speaks the binary [`protocol`] over a WebSocket.
//! The page draws the scene with an orbit camera and sends commands (play, pause, step,
//! reset, speed, parameters); every command is decoded and checked before the simulation sees
//! it, and refused ones are answered with a notice.

pub mod http;
pub mod params;
pub mod protocol;
pub mod sim;

use crate::Scene;
use crate::error::RunError;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;

/// Connections served at once; more are closed at once.
pub const MAX_CONNECTIONS: usize = 32;

/// Where the viewer listens.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ViewOptions {
    /// Address to bind; `127.0.0.1` by default.
    pub host: IpAddr,
    /// Port; `0` picks a free one.
    pub port: u16,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: 8080,
        }
    }
}

/// A running viewer.
pub struct Server {
    addr: SocketAddr,
    to_sim: mpsc::Sender<sim::ToSim>,
    stop: Arc<AtomicBool>,
    acceptor: Option<JoinHandle<()>>,
    sim: Option<JoinHandle<Result<(), RunError>>>,
}

impl Server {
    /// Builds the world, binds the listener and starts the threads.
    ///
    /// # Errors
    /// [`RunError::Scene`] when the world cannot be built, [`RunError::Usage`] when the address
    /// cannot be bound.
    pub fn start(scene: Scene, options: ViewOptions) -> Result<Self, RunError> {
        // Build once here so a bad scene fails before anything listens.
        drop(crate::World::new(&scene)?);
        let listener = TcpListener::bind((options.host, options.port)).map_err(|e| {
            RunError::Usage(format!(
                "cannot listen on {}:{}: {e}",
                options.host, options.port
            ))
        })?;
        let addr = listener
            .local_addr()
            .map_err(|e| RunError::Usage(format!("cannot read the bound address: {e}")))?;
        let (to_sim, rx) = mpsc::channel();
        let sim = std::thread::Builder::new()
            .name("vsim-sim".into())
            .spawn(move || sim::run(scene, &rx))
            .map_err(|e| RunError::Usage(format!("cannot start the simulation thread: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let acceptor = {
            let (stop, to_sim) = (Arc::clone(&stop), to_sim.clone());
            std::thread::Builder::new()
                .name("vsim-accept".into())
                .spawn(move || accept(&listener, &stop, &to_sim))
                .map_err(|e| RunError::Usage(format!("cannot start the acceptor: {e}")))?
        };
        Ok(Self {
            addr,
            to_sim,
            stop,
            acceptor: Some(acceptor),
            sim: Some(sim),
        })
    }

    /// The address it listens on.
    #[must_use]
    pub fn addr(&self) -> SocketAddr {
        self.addr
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

fn accept(listener: &TcpListener, stop: &AtomicBool, to_sim: &mpsc::Sender<sim::ToSim>) {
    let ids = AtomicU64::new(1);
    let open = Arc::new(AtomicUsize::new(0));
    for stream in listener.incoming() {
        if stop.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        if open.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
            drop(stream);
            continue;
        }
        open.fetch_add(1, Ordering::SeqCst);
        let id = ids.fetch_add(1, Ordering::Relaxed);
        let (to_sim, count) = (to_sim.clone(), Arc::clone(&open));
        let spawned = std::thread::Builder::new()
            .name(format!("vsim-conn-{id}"))
            .spawn(move || {
                http::serve(stream, id, &to_sim);
                count.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            // The closure and its stream are dropped: the connection closes; undo the count.
            open.fetch_sub(1, Ordering::SeqCst);
        }
    }
}
