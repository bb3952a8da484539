// The GNG loop with its DMA (issue 10): gng_loop between gng_mm2s (the epoch's samples from a DDR buffer)
// and gng_s2mm (its node and edge tables to another), one AXI4-Lite port for the ARM, one AXI4 master
// port to DDR (the read channels are the MM2S engine's, the write channels the S2MM engine's) and one
// irq. An epoch: the ARM writes the loop's parameters (and loads the graph, or keeps it), the two
// descriptors and CTRL start; the samples stream in, the tables stream out to DDR, and irq rises when
// the last table word's write response is back. Nothing per sample.
// AXI4-Lite (hw/gng_spec.toml): one gng_axil_regs (AW and W taken independently, either may lead, held
// until both are there; BREADY or RREADY low holds the response, never loses it) in front of one register
// space: offsets below SOC_DMA_BASE are gng_loop_regs' (the loop's register file, as gng_loop has it),
// from SOC_DMA_BASE the DMA registers (SOC_REG_*).
// CTRL start checks both descriptors first (address on a beat boundary, length whole beats and not 0):
// a bad one starts neither engine, the epoch is done at once with STATUS's DMA_ERR_DESC bit.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_soc #(
    parameter LANES = 16,           // distance lanes: a power of two, 1..64 (checked in gng_kernel)
    parameter N_MAX = `GNG_N_MAX,   // node slots: a power of two, max(4, LANES)..2**MARK_ENTRY_BITS (checked in gng_loop_core)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..LIST_MAX - 1 (checked in gng_loop_seq)
) (
    input  wire        clk,
    input  wire        rst,
    // AXI4-Lite slave (GP port)
    input  wire [7:0]  s_axil_awaddr,
    input  wire        s_axil_awvalid,
    output wire        s_axil_awready,
    input  wire [31:0] s_axil_wdata,
    input  wire [3:0]  s_axil_wstrb,     // registers are written whole
    input  wire        s_axil_wvalid,
    output wire        s_axil_wready,
    output wire [1:0]  s_axil_bresp,
    output wire        s_axil_bvalid,
    input  wire        s_axil_bready,
    input  wire [7:0]  s_axil_araddr,
    input  wire        s_axil_arvalid,
    output wire        s_axil_arready,
    output wire [31:0] s_axil_rdata,
    output wire [1:0]  s_axil_rresp,
    output wire        s_axil_rvalid,
    input  wire        s_axil_rready,
    // AXI4 master (HP port): reads by gng_mm2s, writes by gng_s2mm
    output wire [0:0]                         m_axi_arid,
    output wire [`GNG_DMA_ADDR_BITS-1:0]      m_axi_araddr,
    output wire [7:0]                         m_axi_arlen,
    output wire [2:0]                         m_axi_arsize,
    output wire [1:0]                         m_axi_arburst,
    output wire [3:0]                         m_axi_arcache,
    output wire [2:0]                         m_axi_arprot,
    output wire                               m_axi_arvalid,
    input  wire                               m_axi_arready,
    input  wire [0:0]                         m_axi_rid,
    input  wire [`GNG_DMA_DATA_BITS-1:0]      m_axi_rdata,
    input  wire [1:0]                         m_axi_rresp,
    input  wire                               m_axi_rlast,
    input  wire                               m_axi_rvalid,
    output wire                               m_axi_rready,
    output wire [0:0]                         m_axi_awid,
    output wire [`GNG_DMA_ADDR_BITS-1:0]      m_axi_awaddr,
    output wire [7:0]                         m_axi_awlen,
    output wire [2:0]                         m_axi_awsize,
    output wire [1:0]                         m_axi_awburst,
    output wire [3:0]                         m_axi_awcache,
    output wire [2:0]                         m_axi_awprot,
    output wire                               m_axi_awvalid,
    input  wire                               m_axi_awready,
    output wire [`GNG_DMA_DATA_BITS-1:0]      m_axi_wdata,
    output wire [`GNG_DMA_DATA_BITS/8-1:0]    m_axi_wstrb,
    output wire                               m_axi_wlast,
    output wire                               m_axi_wvalid,
    input  wire                               m_axi_wready,
    input  wire [0:0]                         m_axi_bid,
    input  wire [1:0]                         m_axi_bresp,
    input  wire                               m_axi_bvalid,
    output wire                               m_axi_bready,
    output wire        irq,              // the epoch is done (its tables are in DDR), until acknowledged
    output wire        trace_valid,      // verification: a search result taken by the loop's sequencer
    output wire [31:0] trace_result,
    output wire [31:0] trace_cycles      // the loop's working cycles
);
    localparam AW = `GNG_DMA_ADDR_BITS;
    localparam LW = `GNG_DMA_LEN_BITS;
    localparam BSH = $clog2(`GNG_DMA_DATA_BITS / 8);
    localparam [7:0] BASE = `GNG_SOC_DMA_BASE;

    generate
        if (`GNG_DMA_DATA_BITS != `GNG_WORD_BITS) begin : g_bad_width
            GNG_SOC_DMA_DATA_BITS_must_equal_the_loops_stream_width bad_parameter();
        end
    endgenerate

    // --- one register space: the loop's registers below BASE, the DMA's from it
    wire        wr_en;
    wire [7:0]  wr_addr, rd_addr;
    /* verilator lint_off UNUSEDSIGNAL */  // reads have no side effect here
    wire        rd_en;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [31:0] wr_data, loop_rdata;
    reg  [31:0] rmux;
    /* verilator lint_off UNUSEDSIGNAL */  // the loop's own irq: the epoch's end is the S2MM engine's done
    wire        loop_irq;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [31:0] smp_tdata, tab_tdata;
    wire        smp_tvalid, smp_tlast, smp_tready, tab_tvalid, tab_tlast, tab_tready;

    gng_axil_regs #(.ADDR_BITS(8)) u_regs (
        .clk(clk), .rst(rst),
        .s_axil_awaddr(s_axil_awaddr), .s_axil_awvalid(s_axil_awvalid), .s_axil_awready(s_axil_awready),
        .s_axil_wdata(s_axil_wdata), .s_axil_wstrb(s_axil_wstrb), .s_axil_wvalid(s_axil_wvalid),
        .s_axil_wready(s_axil_wready), .s_axil_bresp(s_axil_bresp), .s_axil_bvalid(s_axil_bvalid),
        .s_axil_bready(s_axil_bready), .s_axil_araddr(s_axil_araddr), .s_axil_arvalid(s_axil_arvalid),
        .s_axil_arready(s_axil_arready), .s_axil_rdata(s_axil_rdata), .s_axil_rresp(s_axil_rresp),
        .s_axil_rvalid(s_axil_rvalid), .s_axil_rready(s_axil_rready),
        .wr_en(wr_en), .wr_addr(wr_addr), .wr_data(wr_data), .rd_en(rd_en), .rd_addr(rd_addr),
        .rd_data(rd_addr < BASE ? loop_rdata : rmux));

    gng_loop_regs #(.LANES(LANES), .N_MAX(N_MAX), .DEG(DEG)) u_loop (
        .clk(clk), .rst(rst), .wr_en(wr_en && wr_addr < BASE), .wr_addr(wr_addr), .wr_data(wr_data),
        .rd_addr(rd_addr), .rd_data(loop_rdata),
        .s_axis_tdata(smp_tdata), .s_axis_tvalid(smp_tvalid), .s_axis_tlast(smp_tlast), .s_axis_tready(smp_tready),
        .m_axis_tdata(tab_tdata), .m_axis_tvalid(tab_tvalid), .m_axis_tlast(tab_tlast), .m_axis_tready(tab_tready),
        .irq(loop_irq), .trace_valid(trace_valid), .trace_result(trace_result), .trace_cycles(trace_cycles));

    // --- the DMA engines and their registers
    reg  [AW-1:0] mm2s_addr, s2mm_addr;
    reg  [LW-1:0] mm2s_len, s2mm_len;
    reg           go, active, pending, irq_en;
    reg  [6:0]    status;
    reg  [31:0]   epoch_cycles;
    wire          mm2s_err_desc, mm2s_err_resp, s2mm_done, s2mm_err_desc, s2mm_err_resp, s2mm_err_overflow;
    wire [LW-1:0] s2mm_bytes;
    /* verilator lint_off UNUSEDSIGNAL */  // the engines' own working-cycle counters: their benches read them
    wire [31:0]   mm2s_cycles, s2mm_cycles;
    wire          mm2s_busy, mm2s_done, s2mm_busy;  // the epoch's state is `active`, its end the S2MM done
    /* verilator lint_on UNUSEDSIGNAL */
    wire          descs_ok = mm2s_addr[BSH-1:0] == 0 && mm2s_len[BSH-1:0] == 0 && mm2s_len[LW-1:BSH] != 0
                          && s2mm_addr[BSH-1:0] == 0 && s2mm_len[BSH-1:0] == 0 && s2mm_len[LW-1:BSH] != 0;

    gng_mm2s u_mm2s (
        .clk(clk), .rst(rst), .start(go && descs_ok), .desc_addr(mm2s_addr), .desc_len(mm2s_len),
        .busy(mm2s_busy), .done(mm2s_done), .err_desc(mm2s_err_desc), .err_resp(mm2s_err_resp), .cycles(mm2s_cycles),
        .m_axi_arid(m_axi_arid), .m_axi_araddr(m_axi_araddr), .m_axi_arlen(m_axi_arlen), .m_axi_arsize(m_axi_arsize),
        .m_axi_arburst(m_axi_arburst), .m_axi_arcache(m_axi_arcache), .m_axi_arprot(m_axi_arprot),
        .m_axi_arvalid(m_axi_arvalid), .m_axi_arready(m_axi_arready), .m_axi_rid(m_axi_rid),
        .m_axi_rdata(m_axi_rdata), .m_axi_rresp(m_axi_rresp), .m_axi_rlast(m_axi_rlast),
        .m_axi_rvalid(m_axi_rvalid), .m_axi_rready(m_axi_rready),
        .m_axis_tdata(smp_tdata), .m_axis_tvalid(smp_tvalid), .m_axis_tlast(smp_tlast), .m_axis_tready(smp_tready));

    gng_s2mm u_s2mm (
        .clk(clk), .rst(rst), .start(go && descs_ok), .desc_addr(s2mm_addr), .desc_len(s2mm_len),
        .busy(s2mm_busy), .done(s2mm_done), .err_desc(s2mm_err_desc), .err_resp(s2mm_err_resp),
        .err_overflow(s2mm_err_overflow), .bytes(s2mm_bytes), .cycles(s2mm_cycles),
        .s_axis_tdata(tab_tdata), .s_axis_tvalid(tab_tvalid), .s_axis_tlast(tab_tlast), .s_axis_tready(tab_tready),
        .m_axi_awid(m_axi_awid), .m_axi_awaddr(m_axi_awaddr), .m_axi_awlen(m_axi_awlen), .m_axi_awsize(m_axi_awsize),
        .m_axi_awburst(m_axi_awburst), .m_axi_awcache(m_axi_awcache), .m_axi_awprot(m_axi_awprot),
        .m_axi_awvalid(m_axi_awvalid), .m_axi_awready(m_axi_awready), .m_axi_wdata(m_axi_wdata),
        .m_axi_wstrb(m_axi_wstrb), .m_axi_wlast(m_axi_wlast), .m_axi_wvalid(m_axi_wvalid),
        .m_axi_wready(m_axi_wready), .m_axi_bid(m_axi_bid), .m_axi_bresp(m_axi_bresp),
        .m_axi_bvalid(m_axi_bvalid), .m_axi_bready(m_axi_bready));

    assign irq = pending && irq_en;

    // --- the DMA registers and the epoch
    always @(posedge clk) begin
        if (rst) begin
            mm2s_addr <= {AW{1'b0}};
            s2mm_addr <= {AW{1'b0}};
            mm2s_len <= {LW{1'b0}};
            s2mm_len <= {LW{1'b0}};
            go <= 1'b0;
            active <= 1'b0;
            pending <= 1'b0;
            irq_en <= 1'b0;
            status <= 7'd0;
            epoch_cycles <= 32'd0;
        end else begin
            go <= 1'b0;
            if (wr_en && wr_addr >= BASE) begin
                case (wr_addr)
                    `GNG_SOC_REG_MM2S_ADDR: mm2s_addr <= wr_data[AW-1:0];
                    `GNG_SOC_REG_MM2S_LEN: mm2s_len <= wr_data[LW-1:0];
                    `GNG_SOC_REG_S2MM_ADDR: s2mm_addr <= wr_data[AW-1:0];
                    `GNG_SOC_REG_S2MM_LEN: s2mm_len <= wr_data[LW-1:0];
                    `GNG_SOC_REG_CTRL: begin
                        if (wr_data[`GNG_SOC_CTRL_START_BIT] && !active) begin
                            go <= 1'b1;
                            active <= 1'b1;
                            epoch_cycles <= 32'd0;
                        end
                        if (wr_data[`GNG_SOC_CTRL_DONE_BIT]) pending <= 1'b0;
                        irq_en <= wr_data[`GNG_SOC_CTRL_IRQ_EN_BIT];
                    end
                    default: ;
                endcase
            end
            // the epoch: refused at once, or done with the S2MM engine (the MM2S one has finished by then:
            // the loop takes every sample before it writes its tables)
            if (active && !go) epoch_cycles <= epoch_cycles + 32'd1;
            if (go && !descs_ok) begin
                active <= 1'b0;
                pending <= 1'b1;
                status <= 7'd0;
                status[`GNG_DMA_ERR_DESC_BIT] <= 1'b1;
                status[`GNG_SOC_STATUS_S2MM_LSB + `GNG_DMA_ERR_DESC_BIT] <= 1'b1;
            end
            if (active && s2mm_done) begin
                active <= 1'b0;
                pending <= 1'b1;
                status <= 7'd0;
                status[`GNG_DMA_ERR_DESC_BIT] <= mm2s_err_desc;
                status[`GNG_DMA_ERR_RESP_BIT] <= mm2s_err_resp;
                status[`GNG_SOC_STATUS_S2MM_LSB + `GNG_DMA_ERR_DESC_BIT] <= s2mm_err_desc;
                status[`GNG_SOC_STATUS_S2MM_LSB + `GNG_DMA_ERR_RESP_BIT] <= s2mm_err_resp;
                status[`GNG_SOC_STATUS_S2MM_LSB + `GNG_DMA_ERR_OVERFLOW_BIT] <= s2mm_err_overflow;
            end
        end
    end

    // the DMA registers' read side (the loop's is loop_rdata)
    always @* begin
        case (rd_addr)
            `GNG_SOC_REG_MM2S_ADDR: rmux = {{(32 - AW){1'b0}}, mm2s_addr};
            `GNG_SOC_REG_MM2S_LEN: rmux = {{(32 - LW){1'b0}}, mm2s_len};
            `GNG_SOC_REG_S2MM_ADDR: rmux = {{(32 - AW){1'b0}}, s2mm_addr};
            `GNG_SOC_REG_S2MM_LEN: rmux = {{(32 - LW){1'b0}}, s2mm_len};
            `GNG_SOC_REG_CTRL: rmux = ({31'd0, active} << `GNG_SOC_CTRL_START_BIT)
                                    | ({31'd0, pending} << `GNG_SOC_CTRL_DONE_BIT)
                                    | ({31'd0, irq_en} << `GNG_SOC_CTRL_IRQ_EN_BIT);
            `GNG_SOC_REG_STATUS: rmux = {25'd0, status};
            `GNG_SOC_REG_S2MM_BYTES: rmux = {{(32 - LW){1'b0}}, s2mm_bytes};
            `GNG_SOC_REG_EPOCH_CYCLES: rmux = epoch_cycles;
            default: rmux = 32'd0;
        endcase
    end
endmodule
