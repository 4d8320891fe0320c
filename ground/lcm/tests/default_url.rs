//! `LCM_DEFAULT_URL` is honoured. In its own test binary (its own process), because it
//! changes the environment, which is unsound while other threads may read it.
#![allow(clippy::unwrap_used)] // tests may

use lcm::url::{DEFAULT_URL, DEFAULT_URL_ENV, Url};

#[test]
fn default_url_honours_environment() {
    // SAFETY: this binary's only test; no other thread reads or writes the environment.
    unsafe { std::env::set_var(DEFAULT_URL_ENV, "memq://?capacity=7") };
    assert_eq!(Url::parse("").unwrap(), Url::Memq { capacity: 7 });
    let lcm = lcm::Lcm::new("").unwrap();
    assert_eq!(lcm.url(), &Url::Memq { capacity: 7 });
    // SAFETY: as above.
    unsafe { std::env::set_var(DEFAULT_URL_ENV, "") };
    assert_eq!(Url::default_url(), DEFAULT_URL);
    // SAFETY: as above.
    unsafe { std::env::remove_var(DEFAULT_URL_ENV) };
    assert_eq!(Url::default_url(), DEFAULT_URL);
    assert!(matches!(Url::parse("").unwrap(), Url::Udpm(p) if p.port == 7667 && p.ttl == 0));
}
