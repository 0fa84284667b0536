//! The viewer's HTTP side: the embedded page and scripts, and the WebSocket upgrade at `/ws`.
//! A deliberately small HTTP/1.1 subset: `GET` only, one request per connection, heads of at
//! most 8 KiB.

use super::protocol::{MAX_COMMAND_BYTES, Refusal, decode_command};
use super::sim::{Outgoing, ToSim};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::sync::mpsc::{self, Sender};
use std::time::Duration;
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

/// Largest request head, bytes.
const MAX_HEAD: usize = 8 * 1024;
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
        body: include_bytes!("../../assets/index.html"),
    },
    Asset {
        path: "/app.js",
        mime: "text/javascript; charset=utf-8",
        body: include_bytes!("../../assets/app.js"),
    },
    Asset {
        path: "/three.module.min.js",
        mime: "text/javascript; charset=utf-8",
        body: include_bytes!("../../assets/three.module.min.js"),
    },
    Asset {
        path: "/OrbitControls.js",
        mime: "text/javascript; charset=utf-8",
        body: include_bytes!("../../assets/OrbitControls.js"),
    },
    Asset {
        path: "/three.LICENSE",
        mime: "text/plain; charset=utf-8",
        body: include_bytes!("../../assets/three.LICENSE"),
    },
];

fn respond(stream: &mut TcpStream, status: &str, mime: &str, body: &[u8]) {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {mime}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = stream.write_all(head.as_bytes());
    let _ = stream.write_all(body);
    let _ = stream.flush();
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
pub fn serve(mut stream: TcpStream, client: u64, to_sim: &Sender<ToSim>) {
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let mut head = Vec::new();
    {
        let mut reader = BufReader::new((&stream).take(MAX_HEAD as u64 + 1));
        loop {
            let mut line = Vec::new();
            match reader.read_until(b'\n', &mut line) {
                Ok(0) | Err(_) => return,
                Ok(_) => {}
            }
            head.extend_from_slice(&line);
            if head.len() > MAX_HEAD {
                respond(
                    &mut stream,
                    "431 Request Header Fields Too Large",
                    "text/plain",
                    b"too large\n",
                );
                return;
            }
            if line == b"\r\n" || line == b"\n" {
                break;
            }
        }
        // A GET has no body; anything the reader buffered beyond the head is ignored.
    }
    let Ok(text) = std::str::from_utf8(&head) else {
        respond(
            &mut stream,
            "400 Bad Request",
            "text/plain",
            b"bad request\n",
        );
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
        respond(
            &mut stream,
            "405 Method Not Allowed",
            "text/plain",
            b"GET only\n",
        );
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
                let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
                let reply = format!(
                    "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n\
                     Connection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
                );
                if stream.write_all(reply.as_bytes()).is_ok() {
                    session(stream, client, to_sim);
                }
            }
            _ if !(origin_ok && host_ok) => {
                respond(
                    &mut stream,
                    "403 Forbidden",
                    "text/plain",
                    b"local pages only\n",
                );
            }
            _ => respond(
                &mut stream,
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
        Some(a) => respond(&mut stream, "200 OK", a.mime, a.body),
        None => respond(&mut stream, "404 Not Found", "text/plain", b"not found\n"),
    }
}

/// The WebSocket session: commands in, frames out, on one thread (reads time out every 5 ms
/// so frames keep flowing).
fn session(stream: TcpStream, client: u64, to_sim: &Sender<ToSim>) {
    let _ = stream.set_read_timeout(Some(Duration::from_millis(5)));
    let _ = stream.set_nodelay(true);
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_WS_MESSAGE))
        .max_frame_size(Some(MAX_WS_MESSAGE));
    let mut ws = WebSocket::from_raw_socket(stream, Role::Server, Some(config));
    let (tx, rx) = mpsc::channel::<Outgoing>();
    if to_sim.send(ToSim::Join(client, tx)).is_err() {
        return;
    }
    let refuse = |why: String| to_sim.send(ToSim::Refused(client, why)).is_ok();
    'session: loop {
        match ws.read() {
            Ok(Message::Binary(b)) => {
                let ok = match decode_command(&b) {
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
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(tungstenite::Error::Capacity(e)) => {
                // Longer than MAX_WS_MESSAGE: the framing can no longer be trusted; close.
                let _ = refuse(format!(
                    "{e}; commands are at most {MAX_COMMAND_BYTES} bytes; closing the connection"
                ));
                break;
            }
            Err(_) => break,
        }
        // Send everything queued, but of the frames only the newest.
        let mut pending: Vec<Outgoing> = rx.try_iter().collect();
        if let Some(last_frame) = pending
            .iter()
            .rposition(|m| matches!(m, Outgoing::Frame(_)))
        {
            let mut k = 0;
            pending.retain(|m| {
                let keep = !matches!(m, Outgoing::Frame(_)) || k == last_frame;
                k += 1;
                keep
            });
        }
        for m in pending {
            let (Outgoing::Frame(b) | Outgoing::Other(b)) = m;
            if ws.send(Message::binary(b.as_ref().clone())).is_err() {
                break 'session;
            }
        }
    }
    // A refusal queued just before closing is delivered if the socket still takes it.
    for m in rx.try_iter() {
        if let Outgoing::Other(b) = m
            && ws.send(Message::binary(b.as_ref().clone())).is_err()
        {
            break;
        }
    }
    let _ = ws.close(None);
    let _ = ws.flush();
    let _ = to_sim.send(ToSim::Leave(client));
}

#[cfg(test)]
mod tests {
    use super::is_local;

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
