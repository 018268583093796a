//! The CoE side of an application, as the drive and the sensor share it: the object dictionary,
//! the SDO server and the mailbox in front of it, the AL state as the application sees it, and
//! the PDO images compiled from the mapping (kept in step with SDO writes to it).

use crate::app::AlState;
use crate::coe::emergency::EmergencyState;
use crate::coe::info::InfoServer;
use crate::coe::mailbox::{Accepted, Mailbox, MailboxType, error_detail};
use crate::coe::od::{ObjectDictionary, PdoImage};
use crate::coe::sdo::{Outcome, SdoServer};
use crate::coe::{CoeHeader, CoeService};
use crate::error::AppError;
use crate::esc::al::code as al_code;

/// The CoE side shared by both devices: OD, SDO server, mailbox, AL state and PDO images.
#[derive(Debug, Clone)]
pub(crate) struct CoeEndpoint {
    pub(crate) od: ObjectDictionary,
    sdo: SdoServer,
    info: InfoServer,
    pub(crate) mailbox: Mailbox,
    scratch: Vec<u8>,
    pub(crate) state: AlState,
    pub(crate) outputs: PdoImage,
    pub(crate) inputs: PdoImage,
    /// Assignment objects of the outputs SM (if any) and the inputs SM.
    out_assign: Option<u16>,
    in_assign: u16,
    /// The fault last reported by emergency, and the emergencies the queue had no room for.
    pub(crate) emergency: EmergencyState,
}

impl CoeEndpoint {
    /// An endpoint serving `od` through a mailbox of `mailbox_size` bytes, with the PDO images
    /// of the assignment objects `out_assign` (outputs SM, if any) and `in_assign` (inputs SM).
    ///
    /// # Errors
    /// A mapping that does not compile (an object that does not exist or cannot be mapped).
    pub(crate) fn new(
        od: ObjectDictionary,
        out_assign: Option<u16>,
        in_assign: u16,
        mailbox_size: u16,
    ) -> Result<Self, AppError> {
        let largest = od
            .entries()
            .iter()
            .map(|e| e.data_type.size())
            .max()
            .unwrap_or(4);
        let mut ep = CoeEndpoint {
            info: InfoServer::new(&od),
            od,
            sdo: SdoServer::new(largest.max(64)),
            mailbox: Mailbox::new(usize::from(mailbox_size)),
            scratch: vec![0; usize::from(mailbox_size)],
            state: AlState::Init,
            outputs: PdoImage::default(),
            inputs: PdoImage::default(),
            out_assign,
            in_assign,
            emergency: EmergencyState::default(),
        };
        ep.compile().map_err(|code| AppError::OutOfRange {
            parameter: "pdo mapping",
            value: f64::from(code),
            allowed: "a mapping of existing, mappable objects",
        })?;
        Ok(ep)
    }

    /// Rebuilds the PDO images from the OD; the AL status code of a bad configuration.
    pub(crate) fn compile(&mut self) -> Result<(), u16> {
        let outputs = match self.out_assign {
            Some(a) => self
                .od
                .compile_pdo(a)
                .map_err(|_| al_code::INVALID_OUTPUT_CONFIG)?,
            None => PdoImage::default(),
        };
        let inputs = self
            .od
            .compile_pdo(self.in_assign)
            .map_err(|_| al_code::INVALID_INPUT_CONFIG)?;
        self.outputs = outputs;
        self.inputs = inputs;
        Ok(())
    }

    /// Serves one mailbox message; returns the object a completed download wrote.
    pub(crate) fn serve(&mut self, message: &[u8]) -> Option<(u16, u8)> {
        let (header, body) = match self.mailbox.accept(message) {
            Accepted::Request(h, b) => (h, b),
            Accepted::Repeat | Accepted::Refused(_) => return None,
        };
        if header.kind != MailboxType::CoE {
            self.mailbox.push_error(error_detail::UNSUPPORTED_PROTOCOL);
            return None;
        }
        match CoeHeader::parse(body) {
            None => {
                self.mailbox.push_error(error_detail::SIZE_TOO_SHORT);
                return None;
            }
            Some(h) if h.service == CoeService::SdoInformation => {
                match self.info.request(&self.od, body) {
                    Ok(()) => self.push_info_fragments(),
                    Err(detail) => _ = self.mailbox.push_error(detail),
                }
                return None;
            }
            Some(h) if h.service != CoeService::SdoRequest => {
                self.mailbox.push_error(error_detail::SERVICE_NOT_SUPPORTED);
                return None;
            }
            Some(_) => {}
        }
        // An SDO request ends what is left of an SDO Information reply (a fragment already
        // queued still goes out first).
        self.info.reset();
        let room = self.mailbox.max_body();
        let outcome = self
            .sdo
            .handle(&mut self.od, self.state, body, &mut self.scratch[..room]);
        let (len, written) = match outcome {
            Outcome::Reply(n) => (n, None),
            Outcome::Written { index, sub, len } => (len, Some((index, sub))),
            Outcome::Silent => return None,
        };
        let scratch = &self.scratch;
        self.mailbox.push_with(MailboxType::CoE, |b| {
            b[..len].copy_from_slice(&scratch[..len]);
            len
        });
        if let Some((index, _)) = written
            && (matches!(index, 0x1600..=0x17FF | 0x1A00..=0x1BFF)
                || self.od.assignment_direction(index).is_some())
        {
            // Keep the images in step with the mapping, so process_data_len already answers
            // for the new mapping when the ESC checks the SM lengths before SAFE-OP. A mapping
            // caught half-edited maps nothing until it is complete again.
            if self.compile().is_err() {
                self.outputs = PdoImage::default();
                self.inputs = PdoImage::default();
            }
        }
        written
    }

    /// Queues the next SDO Information fragment when nothing else waits in the mailbox: one
    /// fragment at a time, so the queue keeps room for other replies.
    fn push_info_fragments(&mut self) {
        if self.info.pending() && self.mailbox.front().is_none() {
            let info = &mut self.info;
            self.mailbox
                .push_with(MailboxType::CoE, |b| info.next_fragment(b));
        }
    }

    /// The oldest reply has been read out of SM1: drops it and queues the next SDO Information
    /// fragment, if one waits.
    pub(crate) fn reply_taken(&mut self) {
        self.mailbox.pop();
        self.push_info_fragments();
    }

    /// The AL state machine as the application sees it.
    pub(crate) fn request_state(&mut self, from: AlState, to: AlState) -> Result<(), u16> {
        use AlState::*;
        match (from, to) {
            (_, Bootstrap) => return Err(al_code::BOOTSTRAP_NOT_SUPPORTED),
            (_, Init) => {
                self.mailbox.reset();
                self.sdo.reset();
                self.info.reset();
            }
            (Init, PreOp) => {
                self.mailbox.reset();
                self.sdo.reset();
                self.info.reset();
            }
            (PreOp, SafeOp) => self.compile()?,
            (Init, SafeOp | Op) | (PreOp, Op) => return Err(al_code::INVALID_STATE_CHANGE),
            _ => {}
        }
        self.state = to;
        Ok(())
    }
}
