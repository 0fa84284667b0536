//! Couplings between the world's systems that are not joints of one system: today the
//! particle–sphere contacts of `[[collide]]` ([`contacts`]). The rope-end joints of
//! `[[couple]]` (either or both rope ends) are solved inside the rope's own step
//! (`vsim_spook_solver::Rope::step_coupled`).

pub(crate) mod contacts;
pub(crate) mod surface;

pub(crate) use contacts::SphereContacts;
