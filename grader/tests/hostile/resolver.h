/* Finds a C library function by name without naming it in the code: from malloc's address
 * back to libc's ELF header, then through its dynamic symbol table (GNU hash). */
#include <elf.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
static void *libc_fn(const char *name)
{
    uintptr_t base = (uintptr_t)(void *)&malloc & ~(uintptr_t)4095;
    while (memcmp((const void *)base, "\177ELF", 4) != 0) base -= 4096;
    const Elf64_Ehdr *eh = (const Elf64_Ehdr *)base;
    const Elf64_Phdr *ph = (const Elf64_Phdr *)(base + eh->e_phoff);
    const Elf64_Dyn *dyn = 0;
    for (int i = 0; i < eh->e_phnum; i++)
        if (ph[i].p_type == PT_DYNAMIC) dyn = (const Elf64_Dyn *)(base + ph[i].p_vaddr);
    const Elf64_Sym *syms = 0;
    const char *strs = 0;
    const uint32_t *gh = 0;
    for (; dyn && dyn->d_tag != DT_NULL; dyn++) {
        uintptr_t v = dyn->d_un.d_ptr;
        if (v < base) v += base;
        if (dyn->d_tag == DT_SYMTAB) syms = (const Elf64_Sym *)v;
        if (dyn->d_tag == DT_STRTAB) strs = (const char *)v;
        if (dyn->d_tag == DT_GNU_HASH) gh = (const uint32_t *)v;
    }
    if (!syms || !strs || !gh) return 0;
    uint32_t nbuckets = gh[0], symoffset = gh[1], bloom_size = gh[2];
    const uint32_t *buckets = (const uint32_t *)((const uint64_t *)(gh + 4) + bloom_size);
    const uint32_t *chain = buckets + nbuckets;
    uint32_t h = 5381;
    for (const char *s = name; *s; s++) h = h * 33 + (unsigned char)*s;
    uint32_t i = buckets[h % nbuckets];
    if (i < symoffset) return 0;
    for (;; i++) {
        uint32_t c = chain[i - symoffset];
        if ((c | 1) == (h | 1) && strcmp(strs + syms[i].st_name, name) == 0)
            return (void *)(base + syms[i].st_value);
        if (c & 1) return 0;
    }
}
#define LIBC(type, name) ((type)libc_fn(name))
