//! Row padding for texture-to-buffer copies: every padding rule lives here.

/// Layout of one texture copied into a buffer: wgpu needs `bytes_per_row` to be a multiple of
/// [`wgpu::COPY_BYTES_PER_ROW_ALIGNMENT`] (256), so rows are padded and must be unpadded
/// after mapping.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ReadbackLayout {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes per pixel of the texture format.
    pub bytes_per_pixel: u32,
}

impl ReadbackLayout {
    /// Bytes of one unpadded row.
    pub fn unpadded_bytes_per_row(&self) -> u32 {
        self.width * self.bytes_per_pixel
    }

    /// Bytes of one padded row (a multiple of 256).
    pub fn padded_bytes_per_row(&self) -> u32 {
        self.unpadded_bytes_per_row()
            .div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
    }

    /// Size of the buffer that receives the copy.
    pub fn buffer_size(&self) -> u64 {
        u64::from(self.padded_bytes_per_row()) * u64::from(self.height)
    }

    /// The buffer layout for `copy_texture_to_buffer` at byte `offset`.
    pub fn buffer_layout(&self, offset: u64) -> wgpu::TexelCopyBufferLayout {
        wgpu::TexelCopyBufferLayout {
            offset,
            bytes_per_row: Some(self.padded_bytes_per_row()),
            rows_per_image: Some(self.height),
        }
    }

    /// Copies the rows out of a padded buffer (at least [`Self::buffer_size`] bytes) into a
    /// tightly packed vector.
    pub fn unpad(&self, padded: &[u8]) -> Vec<u8> {
        let src = self.padded_bytes_per_row() as usize;
        let dst = self.unpadded_bytes_per_row() as usize;
        let mut out = Vec::with_capacity(dst * self.height as usize);
        for row in padded.chunks_exact(src).take(self.height as usize) {
            out.extend_from_slice(&row[..dst]);
        }
        out
    }

    /// The rows of a padded buffer of 4-byte words (`u32` ids, `f32` depth) as a packed
    /// vector of words in native byte order (what the GPU wrote).
    pub fn unpad_words<T: bytemuck::Pod>(&self, padded: &[u8]) -> Vec<T> {
        let src = self.padded_bytes_per_row() as usize;
        let dst = self.unpadded_bytes_per_row() as usize;
        let mut out: Vec<T> = Vec::with_capacity(dst / 4 * self.height as usize);
        for row in padded.chunks_exact(src).take(self.height as usize) {
            match bytemuck::try_cast_slice::<u8, T>(&row[..dst]) {
                Ok(words) => out.extend_from_slice(words),
                Err(_) => out.extend(
                    row[..dst]
                        .chunks_exact(std::mem::size_of::<T>())
                        .map(bytemuck::pod_read_unaligned::<T>),
                ),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padding_rounds_up_to_256() {
        let l = ReadbackLayout {
            width: 100,
            height: 3,
            bytes_per_pixel: 4,
        };
        assert_eq!(l.padded_bytes_per_row(), 512);
        assert_eq!(l.buffer_size(), 1536);
        let aligned = ReadbackLayout {
            width: 640,
            height: 1,
            bytes_per_pixel: 4,
        };
        assert_eq!(aligned.padded_bytes_per_row(), 2560);
        let mut padded = vec![0u8; 1536];
        for r in 0..3 {
            for b in 0..400 {
                padded[r * 512 + b] = (r * 7 + b % 5) as u8;
            }
        }
        let un = l.unpad(&padded);
        assert_eq!(un.len(), 1200);
        assert_eq!(un[400], 7);
        assert_eq!(un[401], 8);
    }

    #[test]
    fn unpad_words_drops_the_padding_of_each_row() {
        let l = ReadbackLayout {
            width: 3,
            height: 2,
            bytes_per_pixel: 4,
        };
        let mut padded = vec![0xffu8; l.buffer_size() as usize];
        for r in 0..2u32 {
            for x in 0..3u32 {
                let at = (r * l.padded_bytes_per_row() + x * 4) as usize;
                padded[at..at + 4].copy_from_slice(&(r * 10 + x).to_ne_bytes());
            }
        }
        let words: Vec<u32> = l.unpad_words(&padded);
        assert_eq!(words, vec![0, 1, 2, 10, 11, 12]);
    }
}
