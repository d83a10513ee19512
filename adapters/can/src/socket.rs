//! The Linux SocketCAN sink (cargo feature `socketcan`). Tested only in the
//! kernel VM rig; this machine's kernel has no CAN.

use std::time::{Duration, Instant};

use omnisurf_core::wire::can::{CanConfig, CanFrame as WireFrame, CanId, Encoder};
use omnisurf_sinks::{Context, Delivery, Link, Output};
use socketcan::{CanFrame, CanSocket, EmbeddedFrame, ExtendedId, Socket, StandardId};

/// A SocketCAN link, reopened when the interface goes away.
pub struct SocketLink {
    iface: String,
    sock: Option<CanSocket>,
    next_try: Instant,
    enc: Encoder,
    surface: bool,
}

impl SocketLink {
    /// A link to interface `iface` (opened on first use).
    pub fn new(iface: &str, ids: CanConfig, surface: bool) -> Self {
        Self {
            iface: iface.to_owned(),
            sock: None,
            next_try: Instant::now(),
            enc: Encoder::new(ids),
            surface,
        }
    }

    fn socket(&mut self) -> Option<&CanSocket> {
        if self.sock.is_none() && Instant::now() >= self.next_try {
            match CanSocket::open(&self.iface) {
                Ok(s) => {
                    let _ = s.set_write_timeout(Duration::from_millis(50));
                    self.sock = Some(s);
                }
                Err(_) => self.next_try = Instant::now() + Duration::from_millis(200),
            }
        }
        self.sock.as_ref()
    }
}

/// The socketcan crate's frame for one of ours.
pub fn to_socketcan(f: &WireFrame) -> Option<CanFrame> {
    match f.id {
        CanId::Standard(id) => CanFrame::new(StandardId::new(id)?, &f.data),
        CanId::Extended(id) => CanFrame::new(ExtendedId::new(id)?, &f.data),
    }
}

impl Link for SocketLink {
    fn deliver(&mut self, out: &Output, ctx: &Context) -> Delivery {
        let frames = crate::frames_of(&mut self.enc, self.surface, out, ctx);
        if frames.is_empty() {
            return Delivery::Ignored;
        }
        let Some(sock) = self.socket() else {
            return Delivery::Lost;
        };
        let mut ok = true;
        for f in &frames {
            let sent = to_socketcan(f).map(|cf| sock.write_frame(&cf));
            match sent {
                Some(Ok(())) => {}
                Some(Err(e)) => {
                    ok = false;
                    if e.kind() != std::io::ErrorKind::WouldBlock
                        && e.kind() != std::io::ErrorKind::TimedOut
                    {
                        self.sock = None;
                        self.next_try = Instant::now() + Duration::from_millis(200);
                        break;
                    }
                }
                None => ok = false,
            }
        }
        if ok {
            Delivery::Sent
        } else {
            Delivery::Lost
        }
    }

    fn idle(&mut self) {
        let _ = self.socket();
    }

    fn is_up(&self) -> bool {
        self.sock.is_some()
    }
}
