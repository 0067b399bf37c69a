//! FMI 2.0's `darwin64` binary: one universal (fat) Mach-O file holding the x86_64 and
//! the arm64 slice, so that the FMI 2.0 importers that look only in `darwin64` load it on
//! Intel and on Apple-silicon Macs alike. Written with the `fat-macho` crate (what
//! `lipo -create` does); each slice keeps its own code signature.

/// Joins thin Mach-O `slices` (one per architecture) into one universal binary.
pub fn join(slices: Vec<Vec<u8>>) -> Result<Vec<u8>, String> {
    let mut w = fat_macho::FatWriter::new();
    for s in slices {
        w.add(s)
            .map_err(|e| format!("cannot add a slice to the universal binary: {e}"))?;
    }
    let mut out = Vec::new();
    w.write_to(&mut out)
        .map_err(|e| format!("cannot write the universal binary: {e}"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_is_not_mach_o() {
        let e = join(vec![b"\x7fELF not mach-o".to_vec()]).unwrap_err();
        assert!(e.contains("cannot add a slice"), "{e}");
    }
}
