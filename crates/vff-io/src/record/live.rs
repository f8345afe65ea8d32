//! A live view of a run: the log's messages streamed to the Foxglove app over its WebSocket
//! protocol while the run goes on, through the `foxglove` crate's server.
//!
//! A [`LiveView`] is a server on its own [`foxglove::Context`] (no process-wide state: two
//! live views, or a live view beside other logs, do not see each other's channels) with one
//! channel per topic of the log, the same topics, schemas and protobuf messages as the
//! file. Hand it to a recorder ([`RecordOptions::live`](super::RecordOptions::live)): every
//! message the recorder writes to the file also goes to the clients subscribed to its topic,
//! and each trajectory sample broadcasts the simulated time (the server's `time`
//! capability), so Foxglove's clock follows the run. With a [`Pace`] the recorder holds the
//! simulator to the wall clock (`--speed`).
//!
//! Sending never blocks: each client has a bounded queue, and when a client falls behind the
//! oldest messages queued for it are dropped (the SDK's policy).
//!
//! A viewer may connect in the middle of a run: the scene (`/world`) and the static
//! `robot -> sonar` transform of the ring and ideal sensors, sent once at the start, are kept
//! as latched state and sent to each client when it subscribes to their topic. The other
//! topics come again within a second (the grid and the path at 1 Hz, the rest faster).
//!
//! ```no_run
//! # fn demo(setup: &vff_core::sim::Setup) -> Result<(), Box<dyn std::error::Error>> {
//! use vff_io::record::live::{LiveView, Pace};
//! use vff_io::record::{RecordOptions, Recorder};
//! let live = LiveView::start("127.0.0.1:8765")?;
//! println!("open Foxglove and connect to {}", live.url());
//! let options = RecordOptions { live: Some(live.handle(Pace::Speed(1.0))), ..RecordOptions::default() };
//! let mut recorder = Recorder::new(vff_io::record::live::Discard::default(), setup, options)?;
//! vff_core::sim::run(setup, &mut recorder)?;
//! recorder.finish()?;
//! # Ok(()) }
//! ```

use alloc::borrow::ToOwned;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::sync::Arc;
use alloc::vec::Vec;
use core::fmt;
use core::net::SocketAddr;
use core::time::Duration;
use std::io::{self, Seek, SeekFrom, Write};
use std::sync::{Condvar, Mutex};
use std::time::Instant;

use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, Context, RawChannel, WebSocketServer, WebSocketServerHandle};

use super::{MESSAGE_ENCODING, TOPIC_VFH, TOPICS, proto};

/// The address `vff run --live` and `vff-robot --live` listen on unless told otherwise.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Why a live view could not start.
#[derive(Debug)]
pub enum LiveError {
    /// The address is not `HOST:PORT` with an IP address and a port.
    Address {
        /// The address as given.
        given: String,
    },
    /// The server could not start (the port is taken, the address is not this machine's).
    Start {
        /// The address.
        addr: String,
        /// What the server said.
        message: String,
    },
}

impl fmt::Display for LiveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LiveError::Address { given } => write!(
                f,
                "live view address `{given}`: expected HOST:PORT with an IP address, e.g. \
                 {DEFAULT_ADDR}"
            ),
            LiveError::Start { addr, message } => {
                write!(f, "cannot start the live view on {addr}: {message}")
            }
        }
    }
}

impl core::error::Error for LiveError {}

/// How fast a recorder lets a simulated run go while it is watched live.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Simulated time runs `x` times as fast as the wall clock (`1.0`: real time).
    Speed(f64),
    /// As fast as the simulator goes: nothing is held back (a client that cannot keep up
    /// loses the oldest messages queued for it).
    Max,
    /// Not paced by the recorder (the robot: its loop runs on the wall clock already).
    None,
}

/// A message kept as its topic's latest state: the scene, the static transform.
struct Latched {
    /// The channel's index in [`Inner::channels`].
    index: usize,
    key: &'static str,
    log_time: u64,
    data: Vec<u8>,
}

/// Counts the clients' subscriptions, so a run can wait for a viewer, and hands a client
/// that subscribes to a topic with latched state that state at once (a viewer that connects
/// in the middle of a run sees the world without waiting for it to be sent again).
#[derive(Default)]
struct Subscriptions {
    count: Mutex<usize>,
    changed: Condvar,
    channels: Vec<Arc<RawChannel>>,
    latched: Mutex<Vec<Latched>>,
}

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if let Ok(mut n) = self.count.lock() {
            *n += 1;
        }
        self.changed.notify_all();
        if let Ok(latched) = self.latched.lock() {
            for l in latched.iter() {
                if let Some(ch) = self.channels.get(l.index)
                    && ch.id() == channel.id()
                {
                    ch.log_with_meta_to_sink(
                        &l.data,
                        foxglove::PartialMetadata::with_log_time(l.log_time),
                        client.sink_id(),
                    );
                }
            }
        }
    }

    fn on_unsubscribe(&self, _client: Client, _channel: ChannelView) {
        if let Ok(mut n) = self.count.lock() {
            *n = n.saturating_sub(1);
        }
        self.changed.notify_all();
    }
}

/// The server and its channels.
struct Inner {
    // Kept alive for as long as the channels log: they hold only a weak reference.
    _context: Arc<Context>,
    server: Mutex<Option<WebSocketServerHandle>>,
    /// One channel per entry of [`TOPICS`], then [`TOPIC_VFH`].
    channels: Vec<Arc<RawChannel>>,
    subscriptions: Arc<Subscriptions>,
    addr: SocketAddr,
}

/// A Foxglove WebSocket server streaming a run; see the [module docs](self).
pub struct LiveView {
    inner: Arc<Inner>,
}

impl fmt::Debug for LiveView {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LiveView")
            .field("addr", &self.inner.addr)
            .finish_non_exhaustive()
    }
}

impl LiveView {
    /// Start a server on `addr` (`HOST:PORT`, e.g. [`DEFAULT_ADDR`]; port 0 lets the system
    /// choose one, see [`LiveView::addr`]) with the log's channels. Binding to an address
    /// other than loopback exposes the run to the network: only when asked for.
    pub fn start(addr: &str) -> Result<Self, LiveError> {
        let parsed: SocketAddr = addr.parse().map_err(|_| LiveError::Address {
            given: addr.to_owned(),
        })?;
        let context = Context::new();
        let mut channels = Vec::with_capacity(TOPICS.len() + 1);
        let topics = TOPICS
            .iter()
            .copied()
            .chain([(TOPIC_VFH, "foxglove.LaserScan")]);
        for (topic, schema) in topics {
            let channel = ChannelBuilder::new(topic)
                .context(&context)
                .message_encoding(MESSAGE_ENCODING)
                .schema(proto::schema(schema))
                .build_raw()
                .map_err(|e| LiveError::Start {
                    addr: addr.to_owned(),
                    message: e.to_string(),
                })?;
            channels.push(channel);
        }
        let subscriptions = Arc::new(Subscriptions {
            channels: channels.clone(),
            ..Subscriptions::default()
        });
        let server = WebSocketServer::new()
            .name(format!("vff {}", env!("CARGO_PKG_VERSION")))
            .context(&context)
            .bind(parsed.ip().to_string(), parsed.port())
            .capabilities([Capability::Time])
            .listener(Arc::clone(&subscriptions) as Arc<dyn ServerListener>)
            .start_blocking()
            .map_err(|e| LiveError::Start {
                addr: addr.to_owned(),
                message: e.to_string(),
            })?;
        let bound = SocketAddr::new(parsed.ip(), server.port());
        Ok(Self {
            inner: Arc::new(Inner {
                _context: context,
                server: Mutex::new(Some(server)),
                channels,
                subscriptions,
                addr: bound,
            }),
        })
    }

    /// The address the server listens on (with the port the system chose for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.inner.addr
    }

    /// The URL to give Foxglove's "Open connection" (`ws://127.0.0.1:8765`).
    pub fn url(&self) -> String {
        format!("ws://{}", self.inner.addr)
    }

    /// Subscriptions the clients hold now (over all topics).
    pub fn subscriptions(&self) -> usize {
        self.inner.subscriptions.count.lock().map_or(0, |n| *n)
    }

    /// Wait until a client has subscribed to at least one topic, at most `timeout` (`None`:
    /// for ever). Whether one has.
    pub fn wait_for_subscriber(&self, timeout: Option<Duration>) -> bool {
        let s = &self.inner.subscriptions;
        let Ok(mut n) = s.count.lock() else {
            return false;
        };
        let deadline = timeout.map(|t| Instant::now() + t);
        while *n == 0 {
            let wait = match deadline {
                Some(d) => match d.checked_duration_since(Instant::now()) {
                    Some(left) if !left.is_zero() => left,
                    _ => return false,
                },
                None => Duration::from_secs(3600),
            };
            n = match s.changed.wait_timeout(n, wait) {
                Ok((guard, _)) => guard,
                Err(_) => return false,
            };
        }
        true
    }

    /// A handle for a recorder's options, pacing the run as `pace` says.
    pub fn handle(&self, pace: Pace) -> Live {
        Live {
            inner: Arc::clone(&self.inner),
            pace,
        }
    }

    /// Stop the server: every client is told the connection closes. Waits for the server's
    /// tasks to end (milliseconds). Also done on drop.
    pub fn stop(&self) {
        let server = self.inner.server.lock().ok().and_then(|mut s| s.take());
        if let Some(server) = server {
            server.stop().wait_blocking();
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        self.stop();
    }
}

/// A live view as a recorder's option: where its messages go, and how the run is paced.
/// Cheap to clone; equal when it is the same server with the same pace.
#[derive(Clone)]
pub struct Live {
    inner: Arc<Inner>,
    /// How the recorder paces a simulated run.
    pub pace: Pace,
}

impl fmt::Debug for Live {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Live")
            .field("addr", &self.inner.addr)
            .field("pace", &self.pace)
            .finish()
    }
}

impl PartialEq for Live {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.inner, &other.inner) && self.pace == other.pace
    }
}

impl Live {
    /// Send `data` (an encoded message of the topic at `index` in [`TOPICS`], or
    /// `TOPICS.len()` for [`TOPIC_VFH`]) to the clients subscribed to it, at `log_time` ns.
    pub(super) fn send(&self, index: usize, log_time: u64, data: &[u8]) {
        if let Some(channel) = self.inner.channels.get(index)
            && channel.has_sinks()
        {
            channel.log_with_meta(data, foxglove::PartialMetadata::with_log_time(log_time));
        }
    }

    /// [`Live::send`], and keep `data` as the topic's latest state under `key`: a client
    /// that subscribes to the topic later gets it first.
    pub(super) fn send_latched(&self, index: usize, key: &'static str, log_time: u64, data: &[u8]) {
        if let Ok(mut latched) = self.inner.subscriptions.latched.lock() {
            match latched
                .iter_mut()
                .find(|l| l.index == index && l.key == key)
            {
                Some(l) => {
                    l.log_time = log_time;
                    l.data.clear();
                    l.data.extend_from_slice(data);
                }
                None => latched.push(Latched {
                    index,
                    key,
                    log_time,
                    data: data.to_vec(),
                }),
            }
        }
        self.send(index, log_time, data);
    }

    /// Tell the clients the simulated time, ns.
    pub(super) fn time(&self, ns: u64) {
        if let Ok(server) = self.inner.server.lock()
            && let Some(server) = server.as_ref()
        {
            server.broadcast_time(ns);
        }
    }
}

/// A log writer that keeps nothing: for a run that is only watched live, not recorded.
#[derive(Debug, Default, Clone, Copy)]
pub struct Discard {
    pos: u64,
    len: u64,
}

impl Write for Discard {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.pos += buf.len() as u64;
        self.len = self.len.max(self.pos);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Discard {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        let to = match pos {
            SeekFrom::Start(p) => Some(p),
            SeekFrom::End(d) => self.len.checked_add_signed(d),
            SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        };
        self.pos = to.ok_or_else(|| io::Error::other("seek before the start of the log"))?;
        Ok(self.pos)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::tests::{ideal, record};
    use crate::record::{RecordOptions, Recorder, TOPIC_GRID, TOPIC_POSE};
    use foxglove::messages::{Grid, PoseInFrame};
    use prost::Message as _;
    use serde_json::Value;
    use std::net::TcpStream;
    use tungstenite::client::IntoClientRequest;
    use tungstenite::stream::MaybeTlsStream;
    use tungstenite::{Message, WebSocket};

    type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

    fn text(ws: &mut Ws) -> Value {
        loop {
            match ws.read().unwrap() {
                Message::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
                Message::Ping(_) | Message::Pong(_) => {}
                other => panic!("expected a JSON message, got {other:?}"),
            }
        }
    }

    /// A ws-protocol client connected to `live`, past the server's info and advertisement;
    /// the channel id of each topic.
    fn connect(live: &LiveView) -> (Ws, impl Fn(&str) -> u64) {
        let mut req = live.url().into_client_request().unwrap();
        let _ = req
            .headers_mut()
            .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        let (mut ws, _) = tungstenite::connect(req).unwrap();
        if let MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        }
        let info = text(&mut ws);
        assert_eq!(info["op"], "serverInfo");
        assert!(
            info["capabilities"]
                .as_array()
                .unwrap()
                .contains(&Value::from("time"))
        );
        let adv = text(&mut ws);
        assert_eq!(adv["op"], "advertise");
        let channels = adv["channels"].as_array().unwrap().clone();
        assert_eq!(channels.len(), TOPICS.len() + 1, "{adv}");
        let id_of = move |topic: &str| {
            let c = channels.iter().find(|c| c["topic"] == topic).unwrap();
            assert_eq!(c["encoding"], "protobuf");
            assert_eq!(c["schemaEncoding"], "protobuf");
            c["id"].as_u64().unwrap()
        };
        (ws, id_of)
    }

    /// `s` run as fast as it goes, streamed to `live` and recorded nowhere.
    fn watched_run(live: &LiveView, s: &vff_core::sim::Setup) -> vff_core::sim::RunResult {
        let options = RecordOptions {
            live: Some(live.handle(Pace::Max)),
            ..RecordOptions::default()
        };
        let mut rec = Recorder::new(Discard::default(), s, options).unwrap();
        let result = vff_core::sim::run(s, &mut rec).unwrap();
        let _ = rec.finish().unwrap();
        result
    }

    #[test]
    fn a_client_that_connects_after_the_start_still_gets_the_world_and_the_sonar_frame() {
        use crate::record::{FRAME_ROBOT, FRAME_SONAR, TOPIC_TF, TOPIC_WORLD};
        use foxglove::messages::{FrameTransform, SceneUpdate};
        let live = LiveView::start("127.0.0.1:0").unwrap();
        // A whole run with nobody watching (the ideal ring: its sonar frame is static).
        let s = ideal();
        let _ = watched_run(&live, &s);
        // Then a viewer comes.
        let (mut ws, id_of) = connect(&live);
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": id_of(TOPIC_WORLD)}, {"id": 2, "channelId": id_of(TOPIC_TF)}]});
        ws.send(Message::text(sub.to_string())).unwrap();
        let (mut world, mut sonar) = (None, None);
        while world.is_none() || sonar.is_none() {
            let Message::Binary(b) = ws.read().unwrap() else {
                continue;
            };
            if b[0] != 0x01 {
                continue;
            }
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
            let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
            if sub == 1 {
                world = Some((log_time, SceneUpdate::decode(&b[13..]).unwrap()));
            } else {
                let tf = FrameTransform::decode(&b[13..]).unwrap();
                assert_eq!(tf.parent_frame_id, FRAME_ROBOT);
                assert_eq!(tf.child_frame_id, FRAME_SONAR);
                sonar = Some(log_time);
            }
        }
        let (t, world) = world.unwrap();
        assert_eq!(t, 0);
        assert_eq!(world.entities.len(), s.world.obstacles().len() + 2);
        assert!(world.entities.iter().any(|e| e.id == "target"));
        assert_eq!(sonar, Some(0));
    }

    #[test]
    fn a_client_on_an_os_chosen_port_gets_the_grid_and_the_pose_as_their_protobuf_schemas() {
        let live = LiveView::start("127.0.0.1:0").unwrap();
        let port = live.addr().port();
        assert_ne!(port, 0);
        assert_eq!(live.url(), format!("ws://127.0.0.1:{port}"));
        let (mut ws, id_of) = connect(&live);
        let (grid, pose) = (id_of(TOPIC_GRID), id_of(TOPIC_POSE));
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": grid}, {"id": 2, "channelId": pose}]});
        ws.send(Message::text(sub.to_string())).unwrap();
        assert!(live.wait_for_subscriber(Some(Duration::from_secs(10))));
        while live.subscriptions() < 2 {
            assert!(live.wait_for_subscriber(Some(Duration::from_secs(10))));
            std::thread::sleep(Duration::from_millis(2));
        }

        // A whole run, as fast as it goes: the same messages as the file's.
        let s = ideal();
        let result = watched_run(&live, &s);
        let (_, file) = record(&s, RecordOptions::default());
        let file_grids = crate::record::tests::messages(&file)
            .into_iter()
            .filter(|m| m.topic == TOPIC_GRID)
            .count();

        let (mut poses, mut grids, mut times) = (Vec::new(), 0, 0);
        while poses.len() < result.samples.len() || grids < file_grids {
            let Message::Binary(b) = ws.read().unwrap() else {
                continue;
            };
            match b[0] {
                // Message data: subscription id, log time, payload.
                0x01 => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    if sub == 2 {
                        poses.push((log_time, PoseInFrame::decode(&b[13..]).unwrap()));
                    } else {
                        assert_eq!(sub, 1);
                        let g = Grid::decode(&b[13..]).unwrap();
                        assert_eq!(g.column_count, 80);
                        assert_eq!(g.data.len(), 80 * 80);
                        grids += 1;
                    }
                }
                // The simulated time.
                0x02 => times += 1,
                other => panic!("unexpected opcode {other}"),
            }
        }
        assert_eq!(grids, file_grids);
        for ((log_time, p), s) in poses.iter().zip(&result.samples) {
            assert_eq!(*log_time, crate::record::encode::nanos(s.t));
            let pos = p.pose.unwrap().position.unwrap();
            assert_eq!((pos.x, pos.y), (s.x, s.y));
        }
        assert!(times > 0, "no time broadcast");

        // Stopping closes the connection, and quickly.
        let t = Instant::now();
        live.stop();
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
        loop {
            match ws.read() {
                Ok(Message::Close(_)) | Err(_) => break,
                Ok(_) => {}
            }
        }
    }

    #[test]
    fn a_bad_address_or_a_taken_port_is_a_clear_error() {
        let e = LiveView::start("localhost").unwrap_err();
        assert!(e.to_string().contains("`localhost`"), "{e}");
        let live = LiveView::start("127.0.0.1:0").unwrap();
        let taken = live.addr().to_string();
        let e = LiveView::start(&taken).unwrap_err();
        assert!(e.to_string().contains(&taken), "{e}");
    }

    #[test]
    fn a_paced_run_takes_its_simulated_time_at_its_speed() {
        let live = LiveView::start("127.0.0.1:0").unwrap();
        let mut s = ideal();
        s.sim.t_max = 2.0;
        let options = RecordOptions {
            live: Some(live.handle(Pace::Speed(10.0))),
            ..RecordOptions::default()
        };
        let mut rec = Recorder::new(Discard::default(), &s, options).unwrap();
        let t = Instant::now();
        let result = vff_core::sim::run(&s, &mut rec).unwrap();
        let wall = t.elapsed().as_secs_f64();
        let _ = rec.finish().unwrap();
        let simulated = result.samples.last().unwrap().t - result.samples[0].t;
        assert!(
            wall >= simulated / 10.0 - 1e-3,
            "{wall} s for {simulated} s"
        );
        let bad = RecordOptions {
            live: Some(live.handle(Pace::Speed(0.0))),
            ..RecordOptions::default()
        };
        let e = Recorder::new(Discard::default(), &s, bad).unwrap_err();
        assert!(e.to_string().contains("record.live.speed"), "{e}");
    }
}
