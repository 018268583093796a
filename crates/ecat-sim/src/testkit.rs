//! Helpers the devices' unit tests share: a MainDevice's side of the mailbox (an SDO client
//! through the [`Application`] interface), bringing an application to OP, and a drive's output
//! image.

use crate::app::{AlState, Application};
use crate::coe::mailbox::{MailboxHeader, MailboxType};
use crate::coe::sdo::client;
use crate::layout::MAILBOX_SIZE;
use crate::world::World;

/// Wraps a CoE body in a mailbox header with `counter`.
pub(crate) fn mbx(counter: u8, coe: &[u8]) -> Vec<u8> {
    let mut v = MailboxHeader {
        length: coe.len() as u16,
        address: 0,
        channel: 0,
        priority: 0,
        kind: MailboxType::CoE,
        counter,
    }
    .to_bytes()
    .to_vec();
    v.extend_from_slice(coe);
    // The rest of SM0 is padding.
    v.resize(usize::from(MAILBOX_SIZE), 0);
    v
}

/// A MainDevice's SDO client talking to one application through its mailbox.
pub(crate) struct Client {
    /// The mailbox counter of the last request (1 … 7, 0 before the first).
    pub(crate) counter: u8,
}

impl Client {
    fn next(&mut self) -> u8 {
        self.counter = if self.counter >= 7 {
            1
        } else {
            self.counter + 1
        };
        self.counter
    }

    /// One SDO exchange through the Application interface; the CoE part of the reply. CoE
    /// emergencies queued ahead of it are passed over, as a MainDevice's mailbox read sets them
    /// aside (SOEM's does).
    pub(crate) fn exchange(
        &mut self,
        app: &mut dyn Application,
        world: &mut World,
        req: &[u8],
    ) -> Vec<u8> {
        let c = self.next();
        app.mailbox_write(&mbx(c, req), world);
        let r = loop {
            let r = app.next_mailbox_reply().expect("a reply").to_vec();
            app.mailbox_reply_taken();
            if !(r[5] & 0x0F == MailboxType::CoE.code() && r[7] >> 4 == 1) {
                break r;
            }
        };
        let h = MailboxHeader::parse(&r).unwrap();
        assert_eq!(h.kind, MailboxType::CoE);
        assert!(r.len() <= usize::from(MAILBOX_SIZE));
        r[6..6 + usize::from(h.length)].to_vec()
    }

    /// An SDO upload of `index:sub`: the data, or the abort code.
    pub(crate) fn read(
        &mut self,
        app: &mut dyn Application,
        world: &mut World,
        index: u16,
        sub: u8,
    ) -> Result<Vec<u8>, u32> {
        let r = self.exchange(app, world, &client::upload(index, sub));
        if let Some(code) = client::abort_code(&r) {
            return Err(code);
        }
        if r[2] & 0x02 != 0 {
            return Ok(r[6..10 - usize::from((r[2] >> 2) & 3)].to_vec());
        }
        let n = u32::from_le_bytes([r[6], r[7], r[8], r[9]]) as usize;
        assert_eq!(
            r.len(),
            10 + n,
            "no upload a master makes here needs segments"
        );
        Ok(r[10..].to_vec())
    }

    /// An expedited SDO download of `data` to `index:sub`; the abort code if refused.
    pub(crate) fn write(
        &mut self,
        app: &mut dyn Application,
        world: &mut World,
        index: u16,
        sub: u8,
        data: &[u8],
    ) -> Result<(), u32> {
        let r = self.exchange(app, world, &client::download_expedited(index, sub, data));
        client::abort_code(&r).map_or(Ok(()), Err)
    }
}

/// INIT → PRE-OP → SAFE-OP → OP, each accepted.
pub(crate) fn to_op(app: &mut dyn Application) {
    app.request_state(AlState::Init, AlState::PreOp).unwrap();
    app.request_state(AlState::PreOp, AlState::SafeOp).unwrap();
    app.request_state(AlState::SafeOp, AlState::Op).unwrap();
}

/// A drive's RxPDO image: controlword, target position, mode of operation.
pub(crate) fn outputs(word: u16, target: i32, mode: i8) -> [u8; 7] {
    let mut o = [0u8; 7];
    o[..2].copy_from_slice(&word.to_le_bytes());
    o[2..6].copy_from_slice(&target.to_le_bytes());
    o[6] = mode as u8;
    o
}
