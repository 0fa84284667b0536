//! The viewer's wire protocol: binary WebSocket messages, little-endian throughout.
//!
//! Every message starts with two bytes: the protocol [`VERSION`] and a kind.
//!
//! ## Server → page
//!
//! **Catalog** (kind [`KIND_CATALOG`]), sent on connecting and when the scene changes: the
//! scenes the page may pick from (one unless the viewer serves a folder).
//!
//! ```text
//! u16 current (index into the list), u16 count, then per scene: u16 name length, name (UTF-8)
//! ```
//!
//! **Scene** (kind [`KIND_SCENE`]), sent on connecting, after every reset and scene change:
//!
//! ```text
//! u16 name length, name (UTF-8; the scene file's name)
//! u8 quantities                   bit 0: penetration is meaningful (spheres in contact),
//!                                 bit 1: rope constraint violation is meaningful
//! u32 planes    then per plane:   f32 nx, ny, nz, offset            (normal · x = offset)
//! u32 boxes     then per box:     f32 min[3], max[3]; u8 kind        (0 walls, 1 solid)
//! u32 spheres   then per sphere:  f32 centre[3], radius              (static spheres)
//! u32 bodies    then per body:    f32 radius                         (ids 0..n)
//! u32 meshes    then per mesh:    u32 first body, u32 vertices, u32 triangles, u32 [3] per
//!                                 triangle (vertex i is body first + i)
//! u32 polylines then per line:    u32 first body, u32 points, f32 mass per point (kg)
//! u32 pinned    then u32 body id per pinned body
//! u16 params    then per param:   u8 name length, name (UTF-8), f64 value, min, max, u8 flags
//!                                 (bit 0: logarithmic slider, bit 1: whole numbers only),
//!                                 u8 choices, then per choice: u8 length, name (UTF-8)
//!                                 (a choice parameter's values are 0, 1, …: a select widget)
//! u16 plan length, plan (UTF-8; what the accuracy planner chose and why, as `vsim plan`
//!                                 prints it; empty when the scene states no accuracy)
//! ```
//!
//! **Frame** (kind [`KIND_FRAME`]), about 60 per second while running:
//!
//! ```text
//! u64 step, f64 time, kinetic, potential, u32 contacts, f64 max_penetration,
//! f64 max_penetration_ratio, f64 max_rel_violation, f64 step_seconds (wall time of the last
//! step, measured by the viewer), u8 running, f64 speed,
//! u8 timed     then per system that times its phases (`World::for_each_phase_times`, in the
//!              world's order): u8 name length, name (UTF-8), f64 broad, narrow, solve,
//!              integrate (s, the last step's)
//! u16 params   then f64 value per param (the values the simulation uses now)
//! u32 bodies   then f32 x, y, z per body
//! u32 meshes   then per mesh: u32 vertices, then f32 x, y, z per vertex
//! u32 polylines then per line: u32 points, then f32 x, y, z per point
//! ```
//!
//! **Notice** (kind [`KIND_NOTICE`]): `u8 level` (0 info, 1 refused, 2 error), then UTF-8 text.
//!
//! ## Page → server
//!
//! Fixed-length commands of at most [`MAX_COMMAND_BYTES`] bytes: play, pause, step, reset,
//! release (no payload); speed (`f64`); set parameter (`u16 index, f64 value`); drag
//! (`u32 body, f64 x, y, z`); load scene (`u16 index` into the catalog); ack (no payload: the
//! page has taken a frame; the server keeps at most [`MAX_UNACKED_FRAMES`] frames unacked in
//! flight, so a page that falls behind gets the newest frame next instead of a backlog held in
//! socket buffers). Anything else — a wrong version or kind, a wrong length, a text
//! message, a non-finite number — is refused by [`decode_command`] with a reason, and the
//! simulation never sees it.

use vsim_math::Real;

/// Protocol version, the first byte of every message. 2: the catalog, the load command,
/// integer and choice parameters, the scene's name and quantities, the rope violation.
/// 3: the planner's choice in the scene message. 4: each system's phase times in the frame.
pub const VERSION: u8 = 4;
/// Kind byte of a scene message.
pub const KIND_SCENE: u8 = 1;
/// Kind byte of a frame message.
pub const KIND_FRAME: u8 = 2;
/// Kind byte of a notice message.
pub const KIND_NOTICE: u8 = 3;
/// Kind byte of a catalog message.
pub const KIND_CATALOG: u8 = 4;
/// Longest notice text, bytes (the whole message fits a mailbox's notice slot).
pub const MAX_NOTICE_TEXT: usize = super::mailbox::MAX_NOTICE_BYTES - 3;
/// Frames a client may have in flight (sent, not yet acked) before the server waits for an ack.
pub const MAX_UNACKED_FRAMES: u32 = 2;
/// Largest command the page may send, bytes.
pub const MAX_COMMAND_BYTES: usize = 64;

/// Command kind bytes.
mod kind {
    pub const PLAY: u8 = 1;
    pub const PAUSE: u8 = 2;
    pub const STEP: u8 = 3;
    pub const RESET: u8 = 4;
    pub const SPEED: u8 = 5;
    pub const SET_PARAM: u8 = 6;
    pub const DRAG: u8 = 7;
    pub const RELEASE: u8 = 8;
    pub const LOAD: u8 = 9;
    pub const ACK: u8 = 10;
}

/// A command from the page.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// Run in real time.
    Play,
    /// Stop stepping.
    Pause,
    /// Take one step (pauses first).
    Step,
    /// Rebuild the world from the scene (keeping the parameters and the speed).
    Reset,
    /// Simulated seconds per wall-clock second.
    Speed(f64),
    /// Set parameter `index` (of the scene message's list) to `value`.
    SetParam(u16, f64),
    /// Pull body `id` towards a point, m: before every step until [`Command::Release`] (or
    /// a newer drag).
    Drag(u32, [f64; 3]),
    /// Let go of the dragged body.
    Release,
    /// Switch to scene `index` of the catalog.
    Load(u16),
    /// The page has taken a frame (flow control, handled by the connection).
    Ack,
}

/// Why a command was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// Longer than [`MAX_COMMAND_BYTES`].
    #[error("message of {0} bytes is longer than the {MAX_COMMAND_BYTES}-byte limit")]
    TooLong(usize),
    /// Shorter than its header.
    #[error("message of {0} bytes is shorter than its 2-byte header")]
    TooShort(usize),
    /// Wrong protocol version.
    #[error("protocol version {0}, expected {VERSION}")]
    Version(u8),
    /// Unknown kind byte.
    #[error("unknown command kind {0}")]
    Kind(u8),
    /// Right kind, wrong length.
    #[error("command kind {kind} must be {expected} bytes, got {got}")]
    Length {
        /// The command kind.
        kind: u8,
        /// Its length.
        expected: usize,
        /// The message's length.
        got: usize,
    },
    /// A number that is NaN or infinite.
    #[error("command kind {0} carries a non-finite number")]
    NotFinite(u8),
    /// A text message (commands are binary).
    #[error("text messages are not commands")]
    Text,
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(b[at..at + 8].try_into().unwrap_or([0; 8]))
}

/// Decodes one command.
///
/// # Errors
/// A [`Refusal`] naming what is wrong with the message.
pub fn decode_command(b: &[u8]) -> Result<Command, Refusal> {
    if b.len() > MAX_COMMAND_BYTES {
        return Err(Refusal::TooLong(b.len()));
    }
    if b.len() < 2 {
        return Err(Refusal::TooShort(b.len()));
    }
    if b[0] != VERSION {
        return Err(Refusal::Version(b[0]));
    }
    let k = b[1];
    let expected = match k {
        kind::PLAY | kind::PAUSE | kind::STEP | kind::RESET | kind::RELEASE | kind::ACK => 2,
        kind::SPEED => 10,
        kind::SET_PARAM => 12,
        kind::DRAG => 30,
        kind::LOAD => 4,
        _ => return Err(Refusal::Kind(k)),
    };
    if b.len() != expected {
        return Err(Refusal::Length {
            kind: k,
            expected,
            got: b.len(),
        });
    }
    let finite = |x: f64| {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(Refusal::NotFinite(k))
        }
    };
    Ok(match k {
        kind::PLAY => Command::Play,
        kind::PAUSE => Command::Pause,
        kind::STEP => Command::Step,
        kind::RESET => Command::Reset,
        kind::RELEASE => Command::Release,
        kind::ACK => Command::Ack,
        kind::SPEED => Command::Speed(finite(f64_at(b, 2))?),
        kind::SET_PARAM => {
            Command::SetParam(u16::from_le_bytes([b[2], b[3]]), finite(f64_at(b, 4))?)
        }
        kind::LOAD => Command::Load(u16::from_le_bytes([b[2], b[3]])),
        _ => {
            let id = u32::from_le_bytes([b[2], b[3], b[4], b[5]]);
            let p = [f64_at(b, 6), f64_at(b, 14), f64_at(b, 22)];
            for x in p {
                finite(x)?;
            }
            Command::Drag(id, p)
        }
    })
}

/// Encodes one command (what the page sends; used by tests and Rust clients).
#[must_use]
pub fn encode_command(c: &Command) -> Vec<u8> {
    let mut b = vec![VERSION];
    match *c {
        Command::Play => b.push(kind::PLAY),
        Command::Pause => b.push(kind::PAUSE),
        Command::Step => b.push(kind::STEP),
        Command::Reset => b.push(kind::RESET),
        Command::Release => b.push(kind::RELEASE),
        Command::Ack => b.push(kind::ACK),
        Command::Speed(s) => {
            b.push(kind::SPEED);
            b.extend_from_slice(&s.to_le_bytes());
        }
        Command::SetParam(i, v) => {
            b.push(kind::SET_PARAM);
            b.extend_from_slice(&i.to_le_bytes());
            b.extend_from_slice(&v.to_le_bytes());
        }
        Command::Load(i) => {
            b.push(kind::LOAD);
            b.extend_from_slice(&i.to_le_bytes());
        }
        Command::Drag(id, p) => {
            b.push(kind::DRAG);
            b.extend_from_slice(&id.to_le_bytes());
            for x in p {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
    }
    b
}

/// A named numeric parameter the page shows as a slider.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamInfo {
    /// Its name (`dt`, …); at most 255 bytes.
    pub name: String,
    /// Current value.
    pub value: f64,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
    /// Whether the slider is logarithmic.
    pub log: bool,
    /// Whether only whole numbers are meaningful.
    pub integer: bool,
    /// For a choice, the name of each value `0, 1, …`; empty for a number.
    pub choices: Vec<String>,
}

/// A box of the scene message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxInfo {
    /// Smallest corner, m.
    pub min: [f32; 3],
    /// Largest corner, m.
    pub max: [f32; 3],
    /// `true` for a solid box, `false` for walls.
    pub solid: bool,
}

/// Bit of [`SceneMsg::quantities`]: penetration is meaningful (spheres in contact).
pub const QUANTITY_PENETRATION: u8 = 1;
/// Bit of [`SceneMsg::quantities`]: rope constraint violation is meaningful.
pub const QUANTITY_ROPE_VIOLATION: u8 = 2;

/// A mesh of the scene message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshInfo {
    /// Body id of vertex 0 (vertex `i` is body `first_body + i`; the page drags by it).
    pub first_body: u32,
    /// Vertex count.
    pub vertices: u32,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// A polyline of the scene message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolylineInfo {
    /// Body id of point 0.
    pub first_body: u32,
    /// Mass of each point, kg (the page draws heavy ones larger); its length is the point count.
    pub masses: Vec<f32>,
}

/// The scenes the page may pick from.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CatalogMsg {
    /// Index of the scene shown now.
    pub current: u16,
    /// Scene names (file names).
    pub names: Vec<String>,
}

/// The static part of the scene: everything the page builds once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneMsg {
    /// The scene's name (its file name).
    pub name: String,
    /// Which quantities mean something here ([`QUANTITY_PENETRATION`], …).
    pub quantities: u8,
    /// Planes as (unit normal, offset).
    pub planes: Vec<([f32; 3], f32)>,
    /// Boxes.
    pub boxes: Vec<BoxInfo>,
    /// Static spheres as (centre, radius).
    pub spheres: Vec<([f32; 3], f32)>,
    /// Radius of each body, m.
    pub body_radii: Vec<f32>,
    /// The meshes (cloths).
    pub meshes: Vec<MeshInfo>,
    /// The polylines (ropes).
    pub polylines: Vec<PolylineInfo>,
    /// Ids of the pinned bodies.
    pub pinned: Vec<u32>,
    /// The tunable parameters.
    pub params: Vec<ParamInfo>,
    /// What the accuracy planner chose for the scene and why (`Plan::describe`), empty when
    /// the scene states no accuracy; at most 65 535 bytes (cut at a character boundary).
    pub plan: String,
}

/// One frame of the moving state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameMsg {
    /// Steps taken.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Kinetic energy, J.
    pub kinetic: f64,
    /// Potential energy, J.
    pub potential: f64,
    /// Contacts in the last step.
    pub contacts: u32,
    /// Largest penetration in the last step, m.
    pub max_penetration: f64,
    /// Largest penetration over the smaller radius, in the last step.
    pub max_penetration_ratio: f64,
    /// Largest relative rope constraint violation `|g| / l` after the last step.
    pub max_rel_violation: f64,
    /// Wall time of the last step, s (what the viewer measured; the whole step, not per phase).
    pub step_seconds: f64,
    /// Whether the simulation is running.
    pub running: bool,
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    /// Each timed system's phases in the last step: name, then broad, narrow, solve and
    /// integrate, s (at most 255 systems).
    pub phases: Vec<(String, [f64; 4])>,
    /// Current parameter values, in the scene message's order.
    pub params: Vec<f64>,
    /// Body centres, m.
    pub bodies: Vec<[f32; 3]>,
    /// Mesh vertex positions, m.
    pub meshes: Vec<Vec<[f32; 3]>>,
    /// Polyline points, m.
    pub polylines: Vec<Vec<[f32; 3]>>,
}

/// A message from the server, decoded (for tests and Rust clients).
#[derive(Clone, Debug, PartialEq)]
pub enum ServerMsg {
    /// The static scene.
    Scene(SceneMsg),
    /// A frame.
    Frame(FrameMsg),
    /// A notice: level (0 info, 1 refused, 2 error) and text.
    Notice(u8, String),
    /// The scenes to pick from.
    Catalog(CatalogMsg),
}

fn put_u32(b: &mut Vec<u8>, x: usize) {
    b.extend_from_slice(&u32::try_from(x).unwrap_or(u32::MAX).to_le_bytes());
}

/// A string with a `u8` length (cut at a character boundary beyond 255 bytes).
fn put_str8(b: &mut Vec<u8>, s: &str) {
    let mut end = s.len().min(255);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    b.push(end as u8);
    b.extend_from_slice(&s.as_bytes()[..end]);
}

/// A string with a `u16` length (cut at a character boundary beyond 65 535 bytes).
fn put_str16(b: &mut Vec<u8>, s: &str) {
    let mut end = s.len().min(usize::from(u16::MAX));
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    b.extend_from_slice(&(end as u16).to_le_bytes());
    b.extend_from_slice(&s.as_bytes()[..end]);
}

fn put_v3(b: &mut Vec<u8>, v: [f32; 3]) {
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
}

impl SceneMsg {
    /// Encodes the message (into `out`, cleared first).
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(&[VERSION, KIND_SCENE]);
        put_str16(out, &self.name);
        out.push(self.quantities);
        put_u32(out, self.planes.len());
        for &(n, d) in &self.planes {
            put_v3(out, n);
            out.extend_from_slice(&d.to_le_bytes());
        }
        put_u32(out, self.boxes.len());
        for b in &self.boxes {
            put_v3(out, b.min);
            put_v3(out, b.max);
            out.push(u8::from(b.solid));
        }
        put_u32(out, self.spheres.len());
        for &(c, r) in &self.spheres {
            put_v3(out, c);
            out.extend_from_slice(&r.to_le_bytes());
        }
        put_u32(out, self.body_radii.len());
        for r in &self.body_radii {
            out.extend_from_slice(&r.to_le_bytes());
        }
        put_u32(out, self.meshes.len());
        for m in &self.meshes {
            out.extend_from_slice(&m.first_body.to_le_bytes());
            out.extend_from_slice(&m.vertices.to_le_bytes());
            put_u32(out, m.triangles.len());
            for t in &m.triangles {
                for i in t {
                    out.extend_from_slice(&i.to_le_bytes());
                }
            }
        }
        put_u32(out, self.polylines.len());
        for l in &self.polylines {
            out.extend_from_slice(&l.first_body.to_le_bytes());
            put_u32(out, l.masses.len());
            for m in &l.masses {
                out.extend_from_slice(&m.to_le_bytes());
            }
        }
        put_u32(out, self.pinned.len());
        for id in &self.pinned {
            out.extend_from_slice(&id.to_le_bytes());
        }
        out.extend_from_slice(&(self.params.len().min(u16::MAX as usize) as u16).to_le_bytes());
        for p in self.params.iter().take(u16::MAX as usize) {
            put_str8(out, &p.name);
            for x in [p.value, p.min, p.max] {
                out.extend_from_slice(&x.to_le_bytes());
            }
            out.push(u8::from(p.log) | (u8::from(p.integer) << 1));
            let n = p.choices.len().min(255);
            out.push(n as u8);
            for c in &p.choices[..n] {
                put_str8(out, c);
            }
        }
        put_str16(out, &self.plan);
    }
}

impl CatalogMsg {
    /// Encodes the message (into `out`, cleared first).
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(&[VERSION, KIND_CATALOG]);
        out.extend_from_slice(&self.current.to_le_bytes());
        let n = self.names.len().min(usize::from(u16::MAX));
        out.extend_from_slice(&(n as u16).to_le_bytes());
        for name in &self.names[..n] {
            put_str16(out, name);
        }
    }
}

impl FrameMsg {
    /// Encodes the message (into `out`, cleared first, so a buffer is reused).
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend_from_slice(&[VERSION, KIND_FRAME]);
        out.extend_from_slice(&self.step.to_le_bytes());
        for x in [self.time, self.kinetic, self.potential] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.extend_from_slice(&self.contacts.to_le_bytes());
        for x in [
            self.max_penetration,
            self.max_penetration_ratio,
            self.max_rel_violation,
            self.step_seconds,
        ] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        out.push(u8::from(self.running));
        out.extend_from_slice(&self.speed.to_le_bytes());
        out.push(self.phases.len().min(255) as u8);
        for (name, t) in self.phases.iter().take(255) {
            put_str8(out, name);
            for x in t {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out.extend_from_slice(&(self.params.len().min(u16::MAX as usize) as u16).to_le_bytes());
        for v in self.params.iter().take(u16::MAX as usize) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        put_u32(out, self.bodies.len());
        for &p in &self.bodies {
            put_v3(out, p);
        }
        for lists in [&self.meshes, &self.polylines] {
            put_u32(out, lists.len());
            for l in lists {
                put_u32(out, l.len());
                for &p in l {
                    put_v3(out, p);
                }
            }
        }
    }
}

/// Encodes a notice; text beyond [`MAX_NOTICE_TEXT`] bytes is cut at a character boundary.
#[must_use]
pub fn encode_notice(level: u8, text: &str) -> Vec<u8> {
    let mut end = text.len().min(MAX_NOTICE_TEXT);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut b = vec![VERSION, KIND_NOTICE, level];
    b.extend_from_slice(&text.as_bytes()[..end]);
    b
}

/// A truncated or malformed server message.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("malformed server message: {0}")]
pub struct Malformed(pub &'static str);

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], Malformed> {
        let end = self.at.checked_add(n).ok_or(Malformed("length overflow"))?;
        let s = self.b.get(self.at..end).ok_or(Malformed("truncated"))?;
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, Malformed> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, Malformed> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().map_err(|_| Malformed("u16"))?,
        ))
    }
    fn u32(&mut self) -> Result<u32, Malformed> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().map_err(|_| Malformed("u32"))?,
        ))
    }
    fn u64(&mut self) -> Result<u64, Malformed> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().map_err(|_| Malformed("u64"))?,
        ))
    }
    fn f32(&mut self) -> Result<f32, Malformed> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn f64(&mut self) -> Result<f64, Malformed> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn str8(&mut self) -> Result<String, Malformed> {
        let len = usize::from(self.u8()?);
        String::from_utf8(self.take(len)?.to_vec()).map_err(|_| Malformed("string"))
    }
    fn str16(&mut self) -> Result<String, Malformed> {
        let len = usize::from(self.u16()?);
        String::from_utf8(self.take(len)?.to_vec()).map_err(|_| Malformed("string"))
    }
    fn v3(&mut self) -> Result<[f32; 3], Malformed> {
        Ok([self.f32()?, self.f32()?, self.f32()?])
    }
    /// A count whose items need at least `each` bytes: refuses counts the rest cannot hold.
    fn count(&mut self, each: usize) -> Result<usize, Malformed> {
        let n = self.u32()? as usize;
        if n.saturating_mul(each) > self.b.len() - self.at {
            return Err(Malformed("count larger than the message"));
        }
        Ok(n)
    }
}

/// Decodes a server message.
///
/// # Errors
/// [`Malformed`] when it is truncated, has trailing bytes, or a wrong version or kind.
pub fn decode_server(b: &[u8]) -> Result<ServerMsg, Malformed> {
    let mut r = Reader { b, at: 0 };
    if r.u8()? != VERSION {
        return Err(Malformed("version"));
    }
    let msg = match r.u8()? {
        KIND_CATALOG => {
            let current = r.u16()?;
            let mut names = Vec::new();
            for _ in 0..r.u16()? {
                names.push(r.str16()?);
            }
            ServerMsg::Catalog(CatalogMsg { current, names })
        }
        KIND_SCENE => {
            let mut s = SceneMsg {
                name: r.str16()?,
                quantities: r.u8()?,
                ..SceneMsg::default()
            };
            for _ in 0..r.count(16)? {
                s.planes.push((r.v3()?, r.f32()?));
            }
            for _ in 0..r.count(25)? {
                s.boxes.push(BoxInfo {
                    min: r.v3()?,
                    max: r.v3()?,
                    solid: r.u8()? != 0,
                });
            }
            for _ in 0..r.count(16)? {
                s.spheres.push((r.v3()?, r.f32()?));
            }
            for _ in 0..r.count(4)? {
                s.body_radii.push(r.f32()?);
            }
            for _ in 0..r.count(12)? {
                let (first_body, vertices) = (r.u32()?, r.u32()?);
                let mut triangles = Vec::new();
                for _ in 0..r.count(12)? {
                    triangles.push([r.u32()?, r.u32()?, r.u32()?]);
                }
                s.meshes.push(MeshInfo {
                    first_body,
                    vertices,
                    triangles,
                });
            }
            for _ in 0..r.count(8)? {
                let first_body = r.u32()?;
                let mut masses = Vec::new();
                for _ in 0..r.count(4)? {
                    masses.push(r.f32()?);
                }
                s.polylines.push(PolylineInfo { first_body, masses });
            }
            for _ in 0..r.count(4)? {
                s.pinned.push(r.u32()?);
            }
            for _ in 0..r.u16()? {
                let name = r.str8()?;
                let (value, min, max) = (r.f64()?, r.f64()?, r.f64()?);
                let flags = r.u8()?;
                let mut choices = Vec::new();
                for _ in 0..r.u8()? {
                    choices.push(r.str8()?);
                }
                s.params.push(ParamInfo {
                    name,
                    value,
                    min,
                    max,
                    log: flags & 1 != 0,
                    integer: flags & 2 != 0,
                    choices,
                });
            }
            s.plan = r.str16()?;
            ServerMsg::Scene(s)
        }
        KIND_FRAME => {
            let mut f = FrameMsg {
                step: r.u64()?,
                time: r.f64()?,
                kinetic: r.f64()?,
                potential: r.f64()?,
                contacts: r.u32()?,
                max_penetration: r.f64()?,
                max_penetration_ratio: r.f64()?,
                max_rel_violation: r.f64()?,
                step_seconds: r.f64()?,
                running: r.u8()? != 0,
                speed: r.f64()?,
                ..FrameMsg::default()
            };
            for _ in 0..r.u8()? {
                let name = r.str8()?;
                f.phases
                    .push((name, [r.f64()?, r.f64()?, r.f64()?, r.f64()?]));
            }
            for _ in 0..r.u16()? {
                f.params.push(r.f64()?);
            }
            for _ in 0..r.count(12)? {
                f.bodies.push(r.v3()?);
            }
            for target in [&mut f.meshes, &mut f.polylines] {
                for _ in 0..r.count(4)? {
                    let mut l = Vec::new();
                    for _ in 0..r.count(12)? {
                        l.push(r.v3()?);
                    }
                    target.push(l);
                }
            }
            ServerMsg::Frame(f)
        }
        KIND_NOTICE => {
            let level = r.u8()?;
            let text = String::from_utf8_lossy(&b[r.at..]).into_owned();
            r.at = b.len();
            ServerMsg::Notice(level, text)
        }
        _ => return Err(Malformed("kind")),
    };
    if r.at != b.len() {
        return Err(Malformed("trailing bytes"));
    }
    Ok(msg)
}

/// `f64` → `f32` for the wire (positions are drawn, not integrated, by the page).
#[must_use]
pub fn v3(p: vsim_math::Vec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// `Some(x)` when `x` lies in the parameter's `[min, max]`, `None` otherwise (such values are
/// refused, not clamped).
#[must_use]
pub fn in_range(p: &ParamInfo, x: Real) -> Option<Real> {
    (x >= p.min && x <= p.max).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_round_trips_and_has_its_fixed_length() {
        let all = [
            Command::Play,
            Command::Pause,
            Command::Step,
            Command::Reset,
            Command::Release,
            Command::Speed(0.25),
            Command::SetParam(3, 1e-3),
            Command::Drag(7, [1.0, -2.0, 0.5]),
            Command::Load(3),
            Command::Ack,
        ];
        for c in all {
            let b = encode_command(&c);
            assert!(b.len() <= MAX_COMMAND_BYTES);
            assert_eq!(decode_command(&b), Ok(c));
            // One byte more or less is refused.
            let mut longer = b.clone();
            longer.push(0);
            assert!(matches!(
                decode_command(&longer),
                Err(Refusal::Length { .. })
            ));
            if b.len() > 2 {
                assert!(matches!(
                    decode_command(&b[..b.len() - 1]),
                    Err(Refusal::Length { .. })
                ));
            }
        }
    }

    #[test]
    fn malformed_commands_are_refused_with_their_reason() {
        assert_eq!(decode_command(&[]), Err(Refusal::TooShort(0)));
        assert_eq!(decode_command(&[9, 1]), Err(Refusal::Version(9)));
        assert_eq!(
            decode_command(&[1, 1]),
            Err(Refusal::Version(1)),
            "version 1 is gone"
        );
        assert_eq!(decode_command(&[VERSION, 99]), Err(Refusal::Kind(99)));
        assert_eq!(decode_command(&[VERSION; 65]), Err(Refusal::TooLong(65)));
        let nan = encode_command(&Command::Speed(f64::NAN));
        assert_eq!(decode_command(&nan), Err(Refusal::NotFinite(5)));
        let inf = encode_command(&Command::Drag(0, [0.0, f64::INFINITY, 0.0]));
        assert_eq!(decode_command(&inf), Err(Refusal::NotFinite(7)));
    }

    #[test]
    fn server_messages_round_trip_and_truncations_are_caught() {
        let scene = SceneMsg {
            name: "bounce.toml".into(),
            quantities: QUANTITY_PENETRATION,
            planes: vec![([0.0, 1.0, 0.0], 0.5)],
            boxes: vec![BoxInfo {
                min: [-1.0; 3],
                max: [1.0; 3],
                solid: false,
            }],
            spheres: vec![([0.0, 2.0, 0.0], 0.3)],
            body_radii: vec![0.1, 0.2],
            meshes: vec![MeshInfo {
                first_body: 2,
                vertices: 4,
                triangles: vec![[0, 1, 2], [2, 1, 3]],
            }],
            polylines: vec![PolylineInfo {
                first_body: 6,
                masses: vec![0.5; 5],
            }],
            pinned: vec![2, 6],
            params: vec![
                ParamInfo {
                    name: "dt".into(),
                    value: 0.01,
                    min: 0.001,
                    max: 0.04,
                    log: true,
                    integer: false,
                    choices: vec![],
                },
                ParamInfo {
                    name: "cloth.integrator".into(),
                    value: 1.0,
                    min: 0.0,
                    max: 2.0,
                    log: false,
                    integer: true,
                    choices: vec!["a".into(), "b".into(), "c".into()],
                },
            ],
            plan: "plan for 10 output steps:\n  cloth: symplectic_euler x 5 substeps\n".into(),
        };
        let frame = FrameMsg {
            step: 12,
            time: 0.2,
            kinetic: 1.5,
            potential: -3.0,
            contacts: 4,
            max_penetration: 1e-4,
            max_penetration_ratio: 1e-3,
            max_rel_violation: 2e-3,
            step_seconds: 1e-4,
            running: true,
            speed: 0.5,
            phases: vec![("rigid".into(), [1e-5, 2e-5, 3e-5, 4e-6])],
            params: vec![0.01],
            bodies: vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
            meshes: vec![vec![[0.0; 3]; 4]],
            polylines: vec![vec![[1.0; 3]; 5]],
        };
        let mut buf = Vec::new();
        scene.encode(&mut buf);
        assert_eq!(decode_server(&buf), Ok(ServerMsg::Scene(scene)));
        for cut in 0..buf.len() {
            assert!(decode_server(&buf[..cut]).is_err(), "scene cut at {cut}");
        }
        frame.encode(&mut buf);
        assert_eq!(decode_server(&buf), Ok(ServerMsg::Frame(frame)));
        for cut in 0..buf.len() {
            assert!(decode_server(&buf[..cut]).is_err(), "frame cut at {cut}");
        }
        buf.push(0);
        assert!(decode_server(&buf).is_err());
        let catalog = CatalogMsg {
            current: 1,
            names: vec!["a.toml".into(), "b.toml".into()],
        };
        catalog.encode(&mut buf);
        assert_eq!(decode_server(&buf), Ok(ServerMsg::Catalog(catalog)));
        for cut in 0..buf.len() {
            assert!(decode_server(&buf[..cut]).is_err(), "catalog cut at {cut}");
        }
        let n = encode_notice(1, "refused: x");
        assert_eq!(
            decode_server(&n),
            Ok(ServerMsg::Notice(1, "refused: x".into()))
        );
    }
}
