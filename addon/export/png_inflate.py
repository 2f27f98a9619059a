"""PNG files -> their inflated scanlines, on several threads (zlib releases the GIL), for the
native decoder to unfilter (native/cpp/image_io.cpp). Python's zlib inflates about twice as fast
as stb_image's own decoder. Only what the native unfilter handles: 8 bits per channel, grey,
grey + alpha, RGB or RGBA, not interlaced; anything else returns None (stb_image / Blender)."""
import struct
import zlib

_SIG = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {0: 1, 4: 2, 2: 3, 6: 4}  # PNG colour type -> channels


def inflate_png(data):
    """PNG bytes -> (scanlines bytes, width, height, channels) or None."""
    if not data.startswith(_SIG):
        return None
    pos, idat = 8, []
    width = height = channels = None
    while pos + 8 <= len(data):
        length, ctype = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if ctype == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body[:13])
            channels = _CHANNELS.get(colour)
            if depth != 8 or channels is None or interlace != 0:
                return None
        elif ctype == b"IDAT":
            idat.append(body)
        elif ctype == b"IEND":
            break
        pos += 12 + length
    if not idat or width is None:
        return None
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error:
        return None
    if len(raw) != height * (1 + width * channels):
        return None
    return raw, width, height, channels
