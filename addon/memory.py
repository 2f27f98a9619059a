"""How much memory a render may still take: the basis of the film guard (final_render) and of the
automatic texture memory limit (export/textures.py)."""
import os


def available_memory() -> int:
    """Bytes this process may still allocate: the kernel's MemAvailable (the machine's memory if
    that cannot be read), or what is left under an address-space limit (ulimit -v, a farm's
    RLIMIT_AS) if that is less."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError):
            avail = 16 << 30
    try:
        import resource
        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm") as f:
                used = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            avail = min(avail, max(0, soft - used))
    except (ImportError, OSError, ValueError):
        pass
    return avail
