//! The .htex reader on arbitrary bytes, given a valid checksum (appended here) so the fuzzer
//! reaches the parser behind it: a pyramid or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut bytes = data.to_vec();
    bytes.extend_from_slice(&hitex::texture::htex::fnv1a(data).to_le_bytes());
    for b in [data, &bytes[..]] {
        if let Ok(p) = hitex::texture::htex::decode("fuzz.htex", b) {
            for l in &p.levels {
                let _ = l.payload_coords();
            }
        }
    }
});
