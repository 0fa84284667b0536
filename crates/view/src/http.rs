//! The viewer's HTTP side: the embedded page and scripts, and the WebSocket upgrade at `/ws`.
//! A deliberately small HTTP/1.1 subset: `GET` only, one request per connection, heads of at
//! most 8 KiB read within a deadline for the whole head (see the module [`super`] for what
//! keeps it serving under abuse).

use super::Shared;
use super::mailbox::Mailbox;
use super::protocol::{Command, MAX_COMMAND_BYTES, MAX_UNACKED_FRAMES, Refusal, decode_command};
use super::sim::ToSim;
use std::io::{Read, Write};
use std::net::{Shutdown, TcpStream};
use std::sync::Arc;
use std::sync::mpsc::SyncSender;
use std::time::{Duration, Instant};
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

/// Largest request head, bytes.
const MAX_HEAD: usize = 8 * 1024;
/// After refusing a request, how long and how much of the rest is read and discarded.
const LINGER: Duration = Duration::from_secs(2);
const LINGER_BYTES: usize = 4 << 20;
/// A session's read and write timeout: the longest a turn of its loop waits on the socket.
const POLL: Duration = Duration::from_millis(5);
/// Largest WebSocket message the server reads at all; longer ones close the connection.
/// Between [`MAX_COMMAND_BYTES`] and this, a message is refused with a notice.
pub const MAX_WS_MESSAGE: usize = 4096;

/// An embedded file.
struct Asset {
    path: &'static str,
    mime: &'static str,
    body: &'static [u8],
}

const ASSETS: &[Asset] = &[
    Asset {
        path: "/",
        mime: "text/html; charset=utf-8",
        body: include_bytes!("../assets/index.html"),
    },
    Asset {
        path: "/app.js",
        mime: "text/javascript; charset=utf-8",
        body: include_bytes!("../assets/app.js"),
    },
    Asset {
        path: "/three.module.min.js",
        mime: "text/javascript; charset=utf-8",
        body: include_bytes!("../assets/three.module.min.js"),
    },
    Asset {
        path: "/OrbitControls.js",
        mime: "text/javascript; charset=utf-8",
        body: include_bytes!("../assets/OrbitControls.js"),
    },
    Asset {
        path: "/three.LICENSE",
        mime: "text/plain; charset=utf-8",
        body: include_bytes!("../assets/three.LICENSE"),
    },
];

/// Writes a whole response, within `deadline` for all of it.
fn respond(stream: &mut TcpStream, status: &str, mime: &str, body: &[u8], deadline: Instant) {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {mime}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ =
        write_by(stream, head.as_bytes(), deadline).and_then(|()| write_by(stream, body, deadline));
    let _ = stream.flush();
}

/// Writes `bytes` in pieces, each write given only the time left until `deadline`.
fn write_by(stream: &mut TcpStream, mut bytes: &[u8], deadline: Instant) -> std::io::Result<()> {
    while !bytes.is_empty() {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(std::io::ErrorKind::TimedOut.into());
        }
        stream.set_write_timeout(Some(left))?;
        let n = stream.write(&bytes[..bytes.len().min(64 * 1024)])?;
        if n == 0 {
            return Err(std::io::ErrorKind::WriteZero.into());
        }
        bytes = &bytes[n..];
    }
    Ok(())
}

/// Answers an error and closes gracefully: the write side is shut (the client reads the answer
/// and an end of stream), and what the client still sends is read and discarded for a while,
/// so the close does not turn into a reset that would destroy the answer in flight.
fn refuse_and_linger(stream: &mut TcpStream, status: &str, body: &[u8], deadline: Instant) {
    respond(stream, status, "text/plain; charset=utf-8", body, deadline);
    let _ = stream.shutdown(Shutdown::Write);
    let until = Instant::now() + LINGER;
    let mut sink = [0u8; 16 * 1024];
    let mut drained = 0usize;
    while drained < LINGER_BYTES {
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() || stream.set_read_timeout(Some(left)).is_err() {
            break;
        }
        match stream.read(&mut sink) {
            Ok(0) | Err(_) => break,
            Ok(n) => drained += n,
        }
    }
}

/// Reads a request head (up to its blank line) within `deadline` for the whole of it.
enum Head {
    /// The head, and any bytes read after it.
    Complete(Vec<u8>, Vec<u8>),
    /// Longer than [`MAX_HEAD`].
    TooLarge,
    /// The deadline passed first.
    TimedOut,
    /// The client closed or the socket failed (or it was evicted).
    Gone,
}

fn read_head(stream: &mut TcpStream, deadline: Instant) -> Head {
    let mut head = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() || stream.set_read_timeout(Some(left)).is_err() {
            return Head::TimedOut;
        }
        let n = match stream.read(&mut chunk) {
            Ok(0) => return Head::Gone,
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Head::TimedOut;
            }
            Err(_) => return Head::Gone,
        };
        let from = head.len().saturating_sub(3);
        head.extend_from_slice(&chunk[..n]);
        let end = head[from..]
            .windows(4)
            .position(|w| w == b"\r\n\r\n")
            .map(|i| from + i + 4)
            .or_else(|| {
                head[from..]
                    .windows(2)
                    .position(|w| w == b"\n\n")
                    .map(|i| from + i + 2)
            });
        if let Some(end) = end.filter(|&e| e <= MAX_HEAD) {
            let rest = head.split_off(end);
            return Head::Complete(head, rest);
        }
        if head.len() > MAX_HEAD {
            return Head::TooLarge;
        }
    }
}

/// Whether an `Origin` (or `Host`) names this machine's loopback: pages from anywhere else may
/// not drive the simulation.
fn is_local(value: &str) -> bool {
    let host = value
        .trim()
        .trim_start_matches("http://")
        .trim_start_matches("https://");
    let host = host.split('/').next().unwrap_or("");
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(h, _)| h)
    };
    matches!(name, "127.0.0.1" | "localhost" | "::1")
}

/// Serves one connection: a file, or a WebSocket session until the page leaves.
pub(crate) fn serve(
    mut stream: TcpStream,
    client: u64,
    to_sim: &SyncSender<ToSim>,
    shared: &Shared,
    deadline: Duration,
) {
    let _ = stream.set_nodelay(true);
    let head_by = Instant::now() + deadline;
    let (head, early) = match read_head(&mut stream, head_by) {
        Head::Complete(h, rest) => (h, rest),
        Head::TooLarge => {
            shared.count_too_large();
            let by = Instant::now() + deadline;
            refuse_and_linger(
                &mut stream,
                "431 Request Header Fields Too Large",
                b"request head larger than 8 KiB\n",
                by,
            );
            return;
        }
        Head::TimedOut => {
            shared.count_timeout();
            let by = Instant::now() + deadline;
            refuse_and_linger(
                &mut stream,
                "408 Request Timeout",
                b"request head not complete in time\n",
                by,
            );
            return;
        }
        Head::Gone => return,
    };
    let reply_by = Instant::now() + deadline;
    // A file is answered and closed; a refusal closes gracefully (the client may still be
    // sending a body or more headers, which must not turn the close into a reset).
    let mut respond = |status: &str, mime: &str, body: &[u8]| {
        if status.starts_with("200") {
            respond(&mut stream, status, mime, body, reply_by);
        } else {
            refuse_and_linger(&mut stream, status, body, reply_by);
        }
    };
    let Ok(text) = std::str::from_utf8(&head) else {
        respond("400 Bad Request", "text/plain", b"bad request\n");
        return;
    };
    let mut lines = text.lines();
    let request = lines.next().unwrap_or("");
    let mut parts = request.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let header = |name: &str| {
        text.lines().skip(1).find_map(|l| {
            let (k, v) = l.split_once(':')?;
            k.trim()
                .eq_ignore_ascii_case(name)
                .then(|| v.trim().to_string())
        })
    };
    if method != "GET" {
        respond("405 Method Not Allowed", "text/plain", b"GET only\n");
        return;
    }
    let path = target.split('?').next().unwrap_or("");
    if path == "/ws" {
        let key = header("Sec-WebSocket-Key");
        let upgrade = header("Upgrade").is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
        let origin_ok = header("Origin").is_none_or(|o| is_local(&o));
        let host_ok = header("Host").is_some_and(|h| is_local(&h));
        match key {
            Some(key) if upgrade && origin_ok && host_ok => {
                let mailbox = Mailbox::new();
                if !shared.begin_session(client, &mailbox) {
                    respond(
                        "503 Service Unavailable",
                        "text/plain",
                        b"too many viewers connected\n",
                    );
                    return;
                }
                shared.leave_short(client);
                let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
                let reply = format!(
                    "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n\
                     Connection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
                );
                if write_by(&mut stream, reply.as_bytes(), reply_by).is_ok() {
                    session(stream, early, client, to_sim, &mailbox);
                }
                shared.end_session(client);
            }
            _ if !(origin_ok && host_ok) => {
                respond("403 Forbidden", "text/plain", b"local pages only\n");
            }
            _ => respond(
                "400 Bad Request",
                "text/plain",
                b"WebSocket upgrade expected\n",
            ),
        }
        return;
    }
    match ASSETS
        .iter()
        .find(|a| a.path == path || (a.path == "/" && path == "/index.html"))
    {
        Some(a) => respond("200 OK", a.mime, a.body),
        None => respond("404 Not Found", "text/plain", b"not found\n"),
    }
}

/// The WebSocket session: commands in, the mailbox's messages out, on one thread. Reads time
/// out every 5 ms so messages keep flowing; a message is handed to the socket only once the
/// previous one is fully written (writes time out after 5 ms too and resume on the next turn),
/// and a frame only while fewer than [`MAX_UNACKED_FRAMES`] are unacked, so a client that
/// reads slowly holds at most that many frames in the socket buffers (the view lags by at most
/// two frames, not by seconds of backlog) plus the mailbox's bounded few, and skips frames.
fn session(
    stream: TcpStream,
    early: Vec<u8>,
    client: u64,
    to_sim: &SyncSender<ToSim>,
    mailbox: &Arc<Mailbox>,
) {
    let _ = stream.set_read_timeout(Some(POLL));
    let _ = stream.set_write_timeout(Some(POLL));
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_WS_MESSAGE))
        .max_frame_size(Some(MAX_WS_MESSAGE));
    let mut ws = WebSocket::from_partially_read(stream, early, Role::Server, Some(config));
    if to_sim
        .send(ToSim::Join(client, Arc::clone(mailbox)))
        .is_err()
    {
        return;
    }
    let refuse = |why: String| to_sim.send(ToSim::Refused(client, why)).is_ok();
    let mut writing = false;
    // Frames sent and not yet acked by the page.
    let mut unacked = 0u32;
    'session: loop {
        match ws.read() {
            Ok(Message::Binary(b)) => {
                let ok = match decode_command(&b) {
                    Ok(Command::Ack) => {
                        unacked = unacked.saturating_sub(1);
                        true
                    }
                    Ok(c) => to_sim.send(ToSim::Command(client, c)).is_ok(),
                    Err(r) => refuse(r.to_string()),
                };
                if !ok {
                    break;
                }
            }
            Ok(Message::Text(_)) => {
                if !refuse(Refusal::Text.to_string()) {
                    break;
                }
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if would_block(&e) => {}
            Err(tungstenite::Error::Capacity(e)) => {
                // Longer than MAX_WS_MESSAGE: the framing can no longer be trusted; close.
                let _ = refuse(format!(
                    "{e}; commands are at most {MAX_COMMAND_BYTES} bytes; closing the connection"
                ));
                break;
            }
            Err(_) => break,
        }
        // Write: finish the message in flight, then the next ones, until the socket is full.
        loop {
            if writing {
                match ws.flush() {
                    Ok(()) => {
                        writing = false;
                        mailbox.set_in_flight(0);
                    }
                    Err(tungstenite::Error::Io(e)) if would_block(&e) => break,
                    Err(_) => break 'session,
                }
            }
            let Some((m, is_frame)) = mailbox.take(unacked < MAX_UNACKED_FRAMES) else {
                break;
            };
            unacked += u32::from(is_frame);
            mailbox.set_in_flight(m.len());
            writing = true;
            match ws.write(Message::binary(m.as_ref().clone())) {
                Ok(()) => {}
                Err(tungstenite::Error::Io(e)) if would_block(&e) => break,
                Err(_) => break 'session,
            }
        }
    }
    mailbox.close();
    mailbox.set_in_flight(0);
    let _ = ws
        .get_ref()
        .set_write_timeout(Some(Duration::from_millis(200)));
    let _ = ws.close(None);
    let _ = ws.flush();
    let _ = to_sim.send(ToSim::Leave(client));
}

fn would_block(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

#[cfg(test)]
mod tests {
    use super::{Head, MAX_HEAD, is_local, read_head};
    use std::io::Write;
    use std::net::{TcpListener, TcpStream};
    use std::time::{Duration, Instant};

    /// Sends `pieces` (with `pause` between) to a fresh loopback connection and reads its head
    /// with `deadline`.
    fn head_of(pieces: &[&[u8]], pause: Duration, deadline: Duration) -> Head {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let owned: Vec<Vec<u8>> = pieces.iter().map(|p| p.to_vec()).collect();
        let writer = std::thread::spawn(move || {
            let mut c = TcpStream::connect(addr).unwrap();
            for p in owned {
                let _ = c.write_all(&p);
                std::thread::sleep(pause);
            }
            // Held open a moment after the last piece (an end of stream is not a timeout).
            std::thread::sleep(Duration::from_millis(50));
        });
        let (mut s, _) = listener.accept().unwrap();
        let head = read_head(&mut s, Instant::now() + deadline);
        drop(s);
        writer.join().unwrap();
        head
    }

    #[test]
    fn a_head_in_pieces_is_whole_and_what_follows_is_kept() {
        let pieces: [&[u8]; 3] = [b"GET / HT", b"TP/1.1\r\nHost: x\r", b"\n\r\nEARLY"];
        match head_of(&pieces, Duration::from_millis(30), Duration::from_secs(2)) {
            Head::Complete(h, rest) => {
                assert_eq!(h, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n");
                assert_eq!(rest, b"EARLY");
            }
            _ => panic!("not complete"),
        }
        // Bare LF line ends are accepted too.
        let lf: [&[u8]; 1] = [b"GET / HTTP/1.1\nHost: x\n\n"];
        assert!(matches!(
            head_of(&lf, Duration::ZERO, Duration::from_secs(2)),
            Head::Complete(..)
        ));
    }

    #[test]
    fn a_long_or_slow_head_is_refused() {
        let long = vec![b'a'; MAX_HEAD + 1];
        assert!(matches!(
            head_of(&[&long], Duration::ZERO, Duration::from_secs(2)),
            Head::TooLarge
        ));
        // A byte every 50 ms: every read succeeds, the whole head misses its 300 ms.
        let t0 = Instant::now();
        let drip: Vec<&[u8]> = vec![b"G"; 20];
        assert!(matches!(
            head_of(&drip, Duration::from_millis(50), Duration::from_millis(300)),
            Head::TimedOut
        ));
        assert!(t0.elapsed() < Duration::from_secs(3));
    }

    #[test]
    fn only_loopback_origins_are_local() {
        for ok in [
            "http://127.0.0.1:8080",
            "localhost:9",
            "http://[::1]:80",
            "127.0.0.1",
        ] {
            assert!(is_local(ok), "{ok}");
        }
        for bad in [
            "http://evil.example",
            "http://127.0.0.1.evil.example:80",
            "10.0.0.1:80",
            "null",
        ] {
            assert!(!is_local(bad), "{bad}");
        }
    }
}
