//! The spec's `safety.contact` (the supervisor's contact reaction, `[safety] contact_*`):
//! absent, every supervisor has none (the committed fixture); given, every joint's has it
//! with the spec's persistence; a bad value is refused naming it.

use pneumarm_rt::spec::{ContactSpec, Spec};

fn fixture() -> Spec {
    Spec::parse(include_str!("data/arm6_npsmc.json")).expect("fixture parses")
}

fn contact(lead: f64) -> ContactSpec {
    ContactSpec { error_threshold: 0.1, persistence: 0.05, still_band: 0.02, lead, rejoin_rate: 0.5, release_time: 0.2 }
}

#[test]
fn without_contact_no_supervisor_reacts() {
    let arm = fixture().build().unwrap();
    assert!(arm.supervisors[..arm.n].iter().all(|s| s.contact_reaction().is_none()));
}

#[test]
fn with_contact_every_supervisor_reacts_after_the_persistence() {
    let mut spec = fixture();
    spec.safety.contact = Some(contact(0.02));
    let arm = spec.build().unwrap();
    // 0.05 s at the fixture's 1 ms period: 50 periods.
    assert!(arm.supervisors[..arm.n].iter().all(|s| s.contact_reaction().map(|c| c.periods()) == Some(50)));
}

#[test]
fn a_bad_contact_setting_is_refused_by_name() {
    let mut spec = fixture();
    spec.safety.contact = Some(contact(-1.0));
    let e = spec.build().unwrap_err().to_string();
    assert!(e.contains("safety (joint 0)") && e.contains("contact_lead"), "{e}");
}

#[test]
fn the_spec_reads_contact_from_json() {
    let text = include_str!("data/arm6_npsmc.json").replacen(
        "\"safety\": {",
        "\"safety\": {\"contact\": {\"error_threshold\": 0.1, \"persistence\": 0.1, \"still_band\": 0.02, \"lead\": 0.02, \"rejoin_rate\": 0.5, \"release_time\": 0.2}, ",
        1,
    );
    assert_ne!(text, include_str!("data/arm6_npsmc.json"), "the fixture has a safety table");
    let arm = Spec::parse(&text).unwrap().build().unwrap();
    assert_eq!(arm.supervisors[0].contact_reaction().unwrap().periods(), 100);
}
