//! `ground/LINK.md`'s example frame is what the code seals: a foreign client built from
//! the document produces the same bytes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kernel::packet::Body;

/// The example of LINK.md: key bytes 0x00..0x1f, sequence number 1, time tag
/// 1 800 000 000 000 000 µs, one `cmd_disp.NOOP` command with command sequence number 7.
fn example() -> (link::LinkKey, String) {
    let key: [u8; 32] = core::array::from_fn(|i| i as u8);
    let k = link::LinkKey::new(key);
    let cmd = ground::client::encode_command("cmd_disp.NOOP", &[], 7).unwrap();
    let f = ground::client::seal_packet(&k, 1, 1_800_000_000_000_000, Body::Command(cmd)).unwrap();
    (k, f.iter().map(|b| format!("{b:02x}")).collect())
}

#[test]
fn link_md_shows_the_example_frame_the_code_makes() {
    let (k, hex) = example();
    let md = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../LINK.md")).unwrap();
    // The example block: the two-digit hex tokens of each line, in order (comments after).
    let ex = md.split("## Example").nth(1).unwrap();
    let block = ex.split("```").nth(1).unwrap();
    let flat: String = block
        .lines()
        .flat_map(|l| {
            l.split_whitespace()
                .take_while(|t| t.len() == 2 && u8::from_str_radix(t, 16).is_ok())
        })
        .collect();
    if std::env::var_os("PRINT_EXAMPLE").is_some() {
        println!("key id {:#06x}\n{hex}", k.id());
    }
    assert_eq!(flat, hex, "LINK.md does not show the example frame {hex}");
    assert!(
        md.contains(&format!("{:#06x}", k.id())),
        "LINK.md does not give the key id"
    );
}
