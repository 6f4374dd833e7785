//! What a joint costs a board in memory, measured on the target itself (feature
//! `size-symbols`): in the static library built for `thumbv7em-none-eabihf`
//! (`benchmarks/firmware.py` does), each symbol below is a zeroed array as long as one type
//! is there, so `nm -S` of the archive reads off `size_of` as the target's compiler laid it
//! out (usize and pointers are 4 bytes there, 8 on the host). Not for a firmware build.

use crate::controller::PaController;
use crate::joint::PaJoint;
use crate::supervisor::PaSupervisor;
use crate::valve::PaValve;
use core::mem::size_of;
use pneumarm_core::actuation::valve::{ValveParams, ValveState};
use pneumarm_core::control::joint_controller::{JointController, JointControllerState};
use pneumarm_core::safety::supervisor::{SupervisorParams, SupervisorState};

macro_rules! size_symbol {
    ($name:ident, $t:ty) => {
        #[doc = concat!("`size_of::<", stringify!($t), ">()` zero bytes.")]
        #[no_mangle]
        pub static $name: [u8; size_of::<$t>()] = [0; size_of::<$t>()];
    };
}

size_symbol!(PA_SIZEOF_JOINT_CONTROLLER, JointController);
size_symbol!(PA_SIZEOF_JOINT_CONTROLLER_STATE, JointControllerState);
size_symbol!(PA_SIZEOF_SUPERVISOR_PARAMS, SupervisorParams);
size_symbol!(PA_SIZEOF_SUPERVISOR_STATE, SupervisorState);
size_symbol!(PA_SIZEOF_VALVE_PARAMS, ValveParams);
size_symbol!(PA_SIZEOF_VALVE_STATE, ValveState);
size_symbol!(PA_SIZEOF_PA_CONTROLLER, PaController);
size_symbol!(PA_SIZEOF_PA_SUPERVISOR, PaSupervisor);
size_symbol!(PA_SIZEOF_PA_VALVE, PaValve);
size_symbol!(PA_SIZEOF_PA_JOINT, PaJoint);
