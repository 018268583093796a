//! Who refused a state: after a transition that did not complete, every device's AL status
//! (0x0130) and, where its error flag is set, its AL status code (0x0134, ETG.1000.6 Table 11),
//! named by its role on the arm. ethercrab waits for the group's state and reports a time-out;
//! a device that refused says why in its AL status code, and that is what the user needs.

use ethercrab::{Command, MainDevice, RegisterAddress};
use iaac_proto::ethercat::al_status;

use crate::bringup::PreOpGroup;

/// The AL status register's error flag (ETG.1000.6 Table 10, bit 4).
const AL_ERROR_FLAG: u16 = 0x0010;

/// The devices of the line by configured address, each with its name on the arm.
pub(crate) struct Roster {
    devices: Vec<(u16, String)>,
}

impl Roster {
    /// The group's devices; `role` names the one at each group index.
    pub(crate) fn new(
        group: &PreOpGroup,
        md: &MainDevice<'_>,
        role: impl Fn(usize) -> String,
    ) -> Self {
        let devices = group
            .iter(md)
            .enumerate()
            .map(|(i, sd)| {
                let name = format!("{} (`{}`)", role(i), sd.name());
                (sd.configured_address(), name)
            })
            .collect();
        Self { devices }
    }

    /// "drive of joint 1 (`…`) refused it: AL status code 0x0035 (DC invalid sync cycle
    /// time)" for every device with its error flag set; `None` when none has it (the state
    /// was simply not reached in time) or the line does not answer.
    pub(crate) async fn refusals(&self, md: &MainDevice<'_>) -> Option<String> {
        let mut out = Vec::new();
        for (address, name) in &self.devices {
            let status = Command::fprd(*address, RegisterAddress::AlStatus.into())
                .receive::<u16>(md)
                .await
                .ok()?;
            if status & AL_ERROR_FLAG == 0 {
                continue;
            }
            let code = Command::fprd(*address, RegisterAddress::AlStatusCode.into())
                .receive::<u16>(md)
                .await
                .ok()?;
            out.push(format!(
                "{name} refused it: AL status code {code:#06x} ({})",
                al_status::describe(code)
            ));
        }
        (!out.is_empty()).then(|| out.join("; "))
    }
}
