// The GNG sample loop as a peripheral (issue 10's whole loop at a fixed node count): gng_loop_regs (the
// register file around gng_loop_core, with its streams and irq) behind gng_axil_regs, the AXI4-Lite slave
// for the ARM: AW and W accepted independently, each held until the other has arrived and the B channel
// is free, so either may lead and BREADY low never loses a write. The ARM writes the parameters and
// loads the graph once, then nothing per sample.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_loop #(
    parameter LANES = 16,           // distance lanes: a power of two, 1..64 (checked in gng_kernel)
    parameter N_MAX = `GNG_N_MAX,   // node slots: a power of two, max(4, LANES)..2**MARK_ENTRY_BITS (checked in gng_loop_core)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..LIST_MAX - 1 (checked in gng_loop_seq)
) (
    input  wire        clk,
    input  wire        rst,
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
    input  wire [31:0] s_axis_tdata,
    input  wire        s_axis_tvalid,
    input  wire        s_axis_tlast,
    output wire        s_axis_tready,
    output wire [31:0] m_axis_tdata,
    output wire        m_axis_tvalid,
    output wire        m_axis_tlast,
    input  wire        m_axis_tready,
    output wire        irq,
    output wire        trace_valid,      // verification: a search result taken by the sequencer
    output wire [31:0] trace_result,
    output wire [31:0] trace_cycles      // the working cycles (CYCLES)
);
    wire        wr_en;
    wire [7:0]  wr_addr, rd_addr;
    wire [31:0] wr_data, rd_data;
    /* verilator lint_off UNUSEDSIGNAL */  // reads have no side effect here
    wire        rd_en;
    /* verilator lint_on UNUSEDSIGNAL */
    gng_axil_regs #(.ADDR_BITS(8)) u_regs (
        .clk(clk), .rst(rst),
        .s_axil_awaddr(s_axil_awaddr), .s_axil_awvalid(s_axil_awvalid), .s_axil_awready(s_axil_awready),
        .s_axil_wdata(s_axil_wdata), .s_axil_wstrb(s_axil_wstrb), .s_axil_wvalid(s_axil_wvalid),
        .s_axil_wready(s_axil_wready), .s_axil_bresp(s_axil_bresp), .s_axil_bvalid(s_axil_bvalid),
        .s_axil_bready(s_axil_bready), .s_axil_araddr(s_axil_araddr), .s_axil_arvalid(s_axil_arvalid),
        .s_axil_arready(s_axil_arready), .s_axil_rdata(s_axil_rdata), .s_axil_rresp(s_axil_rresp),
        .s_axil_rvalid(s_axil_rvalid), .s_axil_rready(s_axil_rready),
        .wr_en(wr_en), .wr_addr(wr_addr), .wr_data(wr_data), .rd_en(rd_en), .rd_addr(rd_addr), .rd_data(rd_data));

    gng_loop_regs #(.LANES(LANES), .N_MAX(N_MAX), .DEG(DEG)) u_loop (
        .clk(clk), .rst(rst), .wr_en(wr_en), .wr_addr(wr_addr), .wr_data(wr_data), .rd_addr(rd_addr),
        .rd_data(rd_data),
        .s_axis_tdata(s_axis_tdata), .s_axis_tvalid(s_axis_tvalid), .s_axis_tlast(s_axis_tlast),
        .s_axis_tready(s_axis_tready),
        .m_axis_tdata(m_axis_tdata), .m_axis_tvalid(m_axis_tvalid), .m_axis_tlast(m_axis_tlast),
        .m_axis_tready(m_axis_tready),
        .irq(irq), .trace_valid(trace_valid), .trace_result(trace_result), .trace_cycles(trace_cycles));
endmodule
